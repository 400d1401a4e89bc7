# Toolchain: Windows DLLs cross-compiled on Linux with Debian's MinGW-w64 g++, for the target triple
# AUV_MINGW_TRIPLE (x86_64-w64-mingw32 by default, or i686-w64-mingw32). Used through the two entry
# files mingw-w64-x86_64.cmake and mingw-w64-i686.cmake, e.g.
#   cmake -S fmu_src -B build-win64 -DCMAKE_TOOLCHAIN_FILE=$PWD/fmu_src/cmake/mingw-w64-x86_64.cmake -DAUV_LIBRARY_ONLY=ON
# The top-level build uses them for binaries/win64 and binaries/win32 by itself (cmake/platforms.cmake).
# The posix-thread variant is preferred: linked with -static (fmi_platform.cmake) its DLL imports only
# KERNEL32 and msvcrt (winpthread linked in; checked by tests/fmu/test_fmu_win64.py and
# test_platform_windows.py).
if(NOT AUV_MINGW_TRIPLE)
  set(AUV_MINGW_TRIPLE x86_64-w64-mingw32)
endif()
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES AUV_MINGW_TRIPLE AUV_MINGW_CXX)
set(CMAKE_SYSTEM_NAME Windows)
if(AUV_MINGW_TRIPLE MATCHES "^i686")
  set(CMAKE_SYSTEM_PROCESSOR x86)
  set(_package g++-mingw-w64-i686-posix)
else()
  set(CMAKE_SYSTEM_PROCESSOR x86_64)
  set(_package g++-mingw-w64-x86-64-posix)
endif()

if(NOT AUV_MINGW_CXX)
  find_program(AUV_MINGW_CXX NAMES ${AUV_MINGW_TRIPLE}-g++-posix ${AUV_MINGW_TRIPLE}-g++ ${AUV_MINGW_TRIPLE}-g++-win32)
endif()
if(NOT AUV_MINGW_CXX)
  message(FATAL_ERROR "${AUV_MINGW_TRIPLE}-g++ not found: apt-get install ${_package}")
endif()
set(CMAKE_CXX_COMPILER "${AUV_MINGW_CXX}")
find_program(CMAKE_RC_COMPILER NAMES ${AUV_MINGW_TRIPLE}-windres)

set(CMAKE_FIND_ROOT_PATH /usr/${AUV_MINGW_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Eigen is header-only and target-independent: its host CMake package serves the cross build too.
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
