# Toolchain: 64-bit Windows DLLs cross-compiled on Linux with MinGW-w64 (Debian: g++-mingw-w64-x86-64).
#   cmake -S fmu_src -B build-win64 -DCMAKE_TOOLCHAIN_FILE=$PWD/fmu_src/cmake/mingw-w64-x86_64.cmake -DAUV_LIBRARY_ONLY=ON
# The top-level build uses it for binaries/win64 by itself (AUV_FMU_WIN64). The posix-thread
# variant is preferred: linked with -static (fmi_platform.cmake) its DLL imports only KERNEL32 and
# msvcrt (winpthread linked in; checked by tests/fmu/test_fmu_win64.py).
set(CMAKE_SYSTEM_NAME Windows)
set(CMAKE_SYSTEM_PROCESSOR x86_64)
set(_mingw x86_64-w64-mingw32)

if(NOT AUV_MINGW_CXX)
  find_program(AUV_MINGW_CXX NAMES ${_mingw}-g++-posix ${_mingw}-g++ ${_mingw}-g++-win32)
endif()
if(NOT AUV_MINGW_CXX)
  message(FATAL_ERROR "${_mingw}-g++ not found: apt-get install g++-mingw-w64-x86-64")
endif()
set(CMAKE_CXX_COMPILER "${AUV_MINGW_CXX}")
find_program(CMAKE_RC_COMPILER NAMES ${_mingw}-windres)

set(CMAKE_FIND_ROOT_PATH /usr/${_mingw})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Eigen is header-only and target-independent: its host CMake package serves the cross build too.
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
