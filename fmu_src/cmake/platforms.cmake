# The platforms an FMU of this project can carry a binary for: one table, read by the build (which
# platforms a build makes, with which toolchain), by the archives (which binaries/ folder each binary
# goes to), by documentation/platforms.html (how each was built and checked) and, through the report
# a configure writes, by `auv-cosim export-fmu`.
#
# One row per platform: "<FMI 3.0 tuple>|<FMI 2.0 folder, - for none>|<toolchain>|<target>|<minimum>|<check>"
#   toolchain  zig (zig's clang from the PyPI package ziglang) or mingw (Debian's MinGW-w64 g++)
#   target     zig's -target (its glibc or macOS version included), or the MinGW triple
#   minimum    the oldest system the binary is built for (what platforms.html states)
#   check      how the project's tests check the binary (platforms.html; tests/fmu/test_platform_*.py)
# No field may hold a ";" (a CMake list separator) or a "|".
# Several platforms naming one FMI 2.0 folder (darwin64) give one universal binary there (llvm-lipo).
set(AUV_PLATFORM_TABLE
  "x86_64-linux|linux64|zig|x86_64-linux-gnu.2.17|glibc 2.17 (CentOS 7, Ubuntu 14.04 and newer)|run: FMPy and the native C++ harness (every call of the API, bad calls included). glibc symbol versions at most GLIBC_2.17 and NEEDED only glibc (read like auditwheel). exactly the FMI functions exported. bit-identical to the host build on a 60 s schedule"
  "aarch64-linux|-|zig|aarch64-linux-gnu.2.17|glibc 2.17 (CentOS 7, Ubuntu 14.04 and newer)|run under qemu-aarch64 with Debian's arm64 glibc: the C++ harness cross-compiled by Debian's aarch64 g++ (every call, bad calls included), the seeded fuzz of random call sequences, a 60 s schedule bit-identical to x86_64-linux. glibc symbol versions at most GLIBC_2.17, NEEDED only glibc. exactly the FMI functions exported"
  "x86_64-windows|win64|mingw|x86_64-w64-mingw32|64-bit Windows (imports only KERNEL32.dll and msvcrt.dll)|run under wine: the C++ harness cross-compiled by MinGW-w64 (every call, bad calls included), a 60 s schedule against x86_64-linux. imports only Windows system DLLs. exactly the FMI functions exported"
  "x86-windows|win32|mingw|i686-w64-mingw32|32-bit Windows on a CPU with SSE2 (imports only KERNEL32.dll and msvcrt.dll)|run under 32-bit wine (WoW64): the C++ harness cross-compiled by MinGW-w64 i686 (every call, bad calls included), a 60 s schedule against x86_64-linux. PE32 i386, imports only Windows system DLLs. exactly the FMI functions exported, undecorated (cdecl)"
  "x86_64-darwin|darwin64|zig|x86_64-macos.11.0|macOS 11 Big Sur (Intel)|not run (no macOS here): checked statically: Mach-O x86_64 (llvm-lipo -info for the universal darwin64), exactly the FMI functions exported besides the two header symbols zig's linker always exports (llvm-nm), only /usr/lib/libSystem.B.dylib linked (libc++ linked statically), minimum macOS 11.0 (LC_BUILD_VERSION)"
  "aarch64-darwin|darwin64|zig|aarch64-macos.11.0|macOS 11 Big Sur (Apple silicon)|not run (no macOS here): checked statically: Mach-O arm64 (llvm-lipo -info for the universal darwin64), exactly the FMI functions exported besides the two header symbols zig's linker always exports (llvm-nm), only /usr/lib/libSystem.B.dylib linked (libc++ linked statically), minimum macOS 11.0 (LC_BUILD_VERSION), ad-hoc code signature")

# What adds each toolchain (the hint of every "missing" line).
set(AUV_TOOLCHAIN_HINT_zig "pip install ziglang, or pip install '.[export]'")
set(AUV_TOOLCHAIN_HINT_mingw_x86_64-w64-mingw32 "apt-get install g++-mingw-w64-x86-64-posix")
set(AUV_TOOLCHAIN_HINT_mingw_i686-w64-mingw32 "apt-get install g++-mingw-w64-i686-posix")
set(AUV_TOOLCHAIN_HINT_lipo "apt-get install llvm (llvm-lipo)")

#   auv_platform_field(<tuple> <field> <var>)   one field of a row: fmi2, toolchain, target, minimum, check
function(auv_platform_field tuple field out)
  foreach(_row IN LISTS AUV_PLATFORM_TABLE)
    string(REPLACE "|" ";" _cols "${_row}")
    list(GET _cols 0 _tuple)
    if(_tuple STREQUAL tuple)
      set(_fields fmi2 toolchain target minimum check)
      list(FIND _fields "${field}" _i)  # position after the tuple
      if(_i LESS 0)
        message(FATAL_ERROR "auv_platform_field: no field '${field}'")
      endif()
      math(EXPR _i "${_i} + 1")
      list(GET _cols ${_i} _value)
      set(${out} "${_value}" PARENT_SCOPE)
      return()
    endif()
  endforeach()
  message(FATAL_ERROR "No platform '${tuple}' in cmake/platforms.cmake (known: ${AUV_PLATFORM_TUPLES})")
endfunction()

set(AUV_PLATFORM_TUPLES "")
foreach(_row IN LISTS AUV_PLATFORM_TABLE)
  string(REGEX REPLACE "\\|.*" "" _tuple "${_row}")
  list(APPEND AUV_PLATFORM_TUPLES "${_tuple}")
endforeach()

# ---- toolchains -----------------------------------------------------------------------------------
# A toolchain counts only if it runs (`<tool> <argument>` exits 0): a broken install, or one named
# by hand with -DAUV_ZIG=... / -DAUV_MINGW_CXX_<triple>=... that does not run, is missing.
function(_auv_runs exe argument out)
  set(_ok FALSE)
  if(exe AND EXISTS "${exe}")
    execute_process(COMMAND "${exe}" ${argument} RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_QUIET)
    if(_rc EQUAL 0)
      set(_ok TRUE)
    endif()
  endif()
  set(${out} ${_ok} PARENT_SCOPE)
endfunction()

# zig: AUV_ZIG if given, else `zig` on PATH, else the binary of the PyPI package ziglang in the
# build's Python.
function(auv_find_zig out)
  if(AUV_ZIG)
    _auv_runs("${AUV_ZIG}" version _ok)
    if(_ok)
      set(${out} "${AUV_ZIG}" PARENT_SCOPE)
    else()
      set(${out} "" PARENT_SCOPE)
    endif()
    return()
  endif()
  find_program(_zig NAMES zig)
  if(NOT _zig AND Python3_EXECUTABLE)
    execute_process(COMMAND "${Python3_EXECUTABLE}" -c
                            "import os, ziglang; print(os.path.join(os.path.dirname(ziglang.__file__), 'zig'))"
                    OUTPUT_VARIABLE _zig OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _rc)
    if(NOT _rc EQUAL 0 OR NOT EXISTS "${_zig}")
      set(_zig "")
    endif()
  endif()
  _auv_runs("${_zig}" version _ok)
  if(_ok)
    set(AUV_ZIG "${_zig}" CACHE FILEPATH "zig (cross compiler of the Linux and macOS binaries)" FORCE)
    set(${out} "${_zig}" PARENT_SCOPE)
  else()
    set(${out} "" PARENT_SCOPE)
  endif()
endfunction()

function(auv_find_mingw triple out)
  string(MAKE_C_IDENTIFIER "AUV_MINGW_CXX_${triple}" _var)
  find_program(${_var} NAMES ${triple}-g++-posix ${triple}-g++ ${triple}-g++-win32)
  _auv_runs("${${_var}}" --version _ok)
  if(_ok)
    set(${out} "${${_var}}" PARENT_SCOPE)
  else()
    set(${out} "" PARENT_SCOPE)
  endif()
endfunction()

# llvm-lipo makes the universal darwin64 binary; Debian installs it under /usr/lib/llvm-<n>/bin.
function(auv_find_lipo out)
  file(GLOB _llvm_bins /usr/lib/llvm-*/bin /usr/local/opt/llvm/bin /opt/homebrew/opt/llvm/bin)
  find_program(AUV_LIPO NAMES llvm-lipo lipo HINTS ${_llvm_bins})
  set(${out} "${AUV_LIPO}" PARENT_SCOPE)
endfunction()

#   auv_platform_toolchain(<tuple> <compiler var> <missing var>)
# The compiler that builds <tuple> (zig or the MinGW g++), or "" and what is missing, with its package.
function(auv_platform_toolchain tuple compiler missing)
  auv_platform_field(${tuple} toolchain _kind)
  auv_platform_field(${tuple} target _target)
  set(_why "")
  if(_kind STREQUAL "zig")
    auv_find_zig(_cxx)
    if(NOT _cxx)
      set(_why "zig (${AUV_TOOLCHAIN_HINT_zig})")
    endif()
    if(tuple MATCHES "darwin$")
      auv_find_lipo(_lipo)
      if(NOT _lipo)
        list(APPEND _why "llvm-lipo (${AUV_TOOLCHAIN_HINT_lipo})")
      endif()
    endif()
  else()
    auv_find_mingw(${_target} _cxx)
    if(NOT _cxx)
      set(_why "${_target}-g++ (${AUV_TOOLCHAIN_HINT_mingw_${_target}})")
    endif()
  endif()
  if(_why)
    set(_cxx "")
  endif()
  string(REPLACE ";" " and " _why "${_why}")
  set(${compiler} "${_cxx}" PARENT_SCOPE)
  set(${missing} "${_why}" PARENT_SCOPE)
endfunction()
