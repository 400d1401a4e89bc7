# Toolchain: cross-compile with zig's clang (the PyPI package ziglang) for the zig target
# AUV_ZIG_TARGET, e.g. x86_64-linux-gnu.2.17, aarch64-linux-gnu.2.17, x86_64-macos.11.0. zig ships
# for every target what a C++ shared library links against: libc++/libc++abi/libunwind and
# compiler-rt (built on first use, kept in zig's cache, linked statically), glibc's symbol-version
# stubs for the glibc version in the target, and the macOS libSystem stubs, so no sysroot is needed.
#   cmake -S fmu_src -B build-aarch64 -DCMAKE_TOOLCHAIN_FILE=$PWD/fmu_src/cmake/zig.cmake \
#         -DAUV_ZIG_TARGET=aarch64-linux-gnu.2.17 -DAUV_LIBRARY_ONLY=ON
# AUV_ZIG is the zig binary (default: `zig` on PATH, else the one of the ziglang package of the
# first python3 on PATH). The compiler CMake sees is a two-line wrapper (`zig c++ -target ...`)
# written into AUV_ZIG_WRAPPER_DIR (default: <build>/zig-toolchain), as zig is one binary with
# sub-commands (c++, ar, ranlib). AUV_ZIG_CACHE_DIR (optional) is zig's global cache for the
# wrappers; the top-level build passes one folder to every platform, so that zig builds each
# target's runtime libraries once.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES AUV_ZIG AUV_ZIG_TARGET AUV_ZIG_WRAPPER_DIR AUV_ZIG_CACHE_DIR)
if(NOT AUV_ZIG_TARGET)
  message(FATAL_ERROR "zig.cmake: -DAUV_ZIG_TARGET=<zig target> missing (e.g. aarch64-linux-gnu.2.17)")
endif()

if(AUV_ZIG_TARGET MATCHES "^(x86_64|aarch64)-([a-z]+)")
  set(CMAKE_SYSTEM_PROCESSOR "${CMAKE_MATCH_1}")
  set(_os "${CMAKE_MATCH_2}")
else()
  message(FATAL_ERROR "zig.cmake: unsupported target '${AUV_ZIG_TARGET}'")
endif()
if(_os STREQUAL "linux")
  set(CMAKE_SYSTEM_NAME Linux)
elseif(_os STREQUAL "macos")
  set(CMAKE_SYSTEM_NAME Darwin)
  # zig brings the SDK stubs: keep CMake from looking for Xcode and from adding -arch/-isysroot
  set(CMAKE_OSX_SYSROOT "" CACHE PATH "" FORCE)
  set(CMAKE_OSX_ARCHITECTURES "" CACHE STRING "" FORCE)
  set(CMAKE_OSX_DEPLOYMENT_TARGET "" CACHE STRING "" FORCE)
else()
  message(FATAL_ERROR "zig.cmake: unsupported operating system in '${AUV_ZIG_TARGET}'")
endif()

if(NOT AUV_ZIG)
  find_program(AUV_ZIG NAMES zig)
endif()
if(NOT AUV_ZIG)
  find_program(_python NAMES python3 python)
  if(_python)
    execute_process(COMMAND "${_python}" -c
                            "import os, ziglang; print(os.path.join(os.path.dirname(ziglang.__file__), 'zig'))"
                    OUTPUT_VARIABLE AUV_ZIG OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
endif()
if(NOT AUV_ZIG OR NOT EXISTS "${AUV_ZIG}")
  message(FATAL_ERROR "zig.cmake: zig not found (pip install ziglang, or pass -DAUV_ZIG=<zig binary>)")
endif()

if(NOT AUV_ZIG_WRAPPER_DIR)
  set(AUV_ZIG_WRAPPER_DIR "${CMAKE_BINARY_DIR}/zig-toolchain")
endif()
set(_env "")
if(AUV_ZIG_CACHE_DIR)
  set(_env "ZIG_GLOBAL_CACHE_DIR='${AUV_ZIG_CACHE_DIR}' ZIG_LOCAL_CACHE_DIR='${AUV_ZIG_CACHE_DIR}' ")
endif()
foreach(_tool "c++|c++ -target ${AUV_ZIG_TARGET}" "ar|ar" "ranlib|ranlib")
  string(REPLACE "|" ";" _tool "${_tool}")
  list(GET _tool 0 _name)
  list(GET _tool 1 _command)
  # written beside, then copied with the execute bits (file(CHMOD) needs CMake 3.19)
  file(CONFIGURE OUTPUT "${AUV_ZIG_WRAPPER_DIR}/text/zig-${_name}"
       CONTENT "#!/bin/sh\n${_env}exec '${AUV_ZIG}' ${_command} \"$@\"\n" @ONLY)
  file(COPY "${AUV_ZIG_WRAPPER_DIR}/text/zig-${_name}" DESTINATION "${AUV_ZIG_WRAPPER_DIR}"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
endforeach()
set(CMAKE_CXX_COMPILER "${AUV_ZIG_WRAPPER_DIR}/zig-c++")
set(CMAKE_AR "${AUV_ZIG_WRAPPER_DIR}/zig-ar" CACHE FILEPATH "" FORCE)
set(CMAKE_RANLIB "${AUV_ZIG_WRAPPER_DIR}/zig-ranlib" CACHE FILEPATH "" FORCE)
set(AUV_ZIG_TOOLCHAIN ON)

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Eigen is header-only and target-independent: its host CMake package serves the cross build too.
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
