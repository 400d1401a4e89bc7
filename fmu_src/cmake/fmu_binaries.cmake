# The binaries/ of every FMU archive: which platforms a build makes, one nested build of this same
# tree per cross-compiled platform (every FMU library of the project in it, so each platform is
# compiled once for all FMUs and both FMI versions), the universal darwin64 binary, and the rows of
# documentation/platforms.html. The platforms themselves are the table of cmake/platforms.cmake.
#
#   auv_fmu_library(<target> MAP <exports map> [SUBDIR <folder>])
#       An FMU's shared library: no "lib" prefix, exactly the functions of <map> exported, the C++
#       runtime linked in (fmi_platform.cmake), built into <build>/<SUBDIR>/ (the FMI 3.0 library has
#       the FMI 2.0 one's file name, so one of them needs its own folder). Registers it, so that every
#       platform build makes it and auv_fmu_binaries can find it.
#   auv_select_platforms()
#       Reads AUV_FMU_PLATFORMS (and AUV_FMU_WIN64) and sets AUV_CROSS_PLATFORMS (the cross-compiled
#       tuples) and AUV_NATIVE_IN_ARCHIVES (when it is false, this machine's own FMU libraries are
#       left out of `all`); writes <build>/fmu_platforms.txt, one line per platform:
#       "<tuple>|native|<compiler>", "<tuple>|built|<toolchain>" or "<tuple>|missing|<what, package>".
#   auv_add_platform_builds()
#       The nested builds (ExternalProject auv_platform_<tuple>) and the llvm-lipo steps.
#   auv_fmu_binaries(<target> <FMI version> <binaries var> <depends var> <rows file>)
#       For auv_fmu_archive: "<folder>|<file>" per binaries/ folder, what packing waits for, and the
#       platforms.html rows (written to <rows file>, read by cmake/platform_table.cmake).

include_guard(GLOBAL)

function(auv_fmu_library target)
  cmake_parse_arguments(PARSE_ARGV 1 A "" "MAP;SUBDIR" "")
  set(_dir "${CMAKE_CURRENT_BINARY_DIR}")
  if(A_SUBDIR)
    set(_dir "${_dir}/${A_SUBDIR}")
  endif()
  set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${_dir}" RUNTIME_OUTPUT_DIRECTORY "${_dir}"
                                             ARCHIVE_OUTPUT_DIRECTORY "${_dir}" AUV_FMU_SUBDIR "${A_SUBDIR}")
  auv_fmu_link_rules(${target} "${A_MAP}")
  set_property(GLOBAL APPEND PROPERTY AUV_FMU_LIBRARIES ${target})
endfunction()

# The shared-library file name of <target> on the platform <tuple>, relative to that platform's build.
function(_auv_library_file target tuple out)
  get_target_property(_name ${target} OUTPUT_NAME)
  if(NOT _name)
    set(_name ${target})
  endif()
  get_target_property(_subdir ${target} AUV_FMU_SUBDIR)
  if(tuple MATCHES "windows$")
    set(_ext .dll)
  elseif(tuple MATCHES "darwin$")
    set(_ext .dylib)
  else()
    set(_ext .so)
  endif()
  if(_subdir)
    set(${out} "${_subdir}/${_name}${_ext}" PARENT_SCOPE)
  else()
    set(${out} "${_name}${_ext}" PARENT_SCOPE)
  endif()
endfunction()

function(auv_select_platforms)
  set(_requested "")
  set(_required FALSE)
  if(AUV_FMU_PLATFORMS STREQUAL "")
    # the default (pip install .): this machine's binary, and 64-bit Windows where MinGW-w64 is
    if(NOT WIN32 AND NOT AUV_FMU_WIN64 STREQUAL "OFF")
      set(_requested x86_64-windows)
      if(AUV_FMU_WIN64 STREQUAL "ON")
        set(_required TRUE)
      endif()
    endif()
  elseif(AUV_FMU_PLATFORMS STREQUAL "all")
    set(_requested ${AUV_PLATFORM_TUPLES})
    set(_required TRUE)
  elseif(AUV_FMU_PLATFORMS STREQUAL "available")
    set(_requested ${AUV_PLATFORM_TUPLES})
  else()
    foreach(_tuple IN LISTS AUV_FMU_PLATFORMS)
      if(NOT _tuple IN_LIST AUV_PLATFORM_TUPLES)
        message(FATAL_ERROR "AUV_FMU_PLATFORMS: unknown platform '${_tuple}' (known: ${AUV_PLATFORM_TUPLES}, or all, available)")
      endif()
    endforeach()
    set(_requested ${AUV_FMU_PLATFORMS})
    set(_required TRUE)
  endif()
  if(AUV_SANITIZE)
    set(_requested "")  # instrumented host builds only
  endif()

  set(_cross "")
  set(_missing "")
  set(_report "")
  foreach(_tuple IN LISTS _requested)
    auv_platform_toolchain(${_tuple} _cxx _why)
    if(_cxx)
      list(APPEND _cross ${_tuple})
      get_filename_component(_tool "${_cxx}" NAME)
      string(APPEND _report "${_tuple}|built|${_tool}\n")
      set(AUV_PLATFORM_CXX_${_tuple} "${_cxx}" PARENT_SCOPE)
    else()
      list(APPEND _missing "${_tuple}: no ${_why}")
      string(APPEND _report "${_tuple}|missing|${_why}\n")
    endif()
  endforeach()
  set(_native TRUE)
  if(AUV_FMI3_PLATFORM IN_LIST _cross)
    set(_native FALSE)  # the cross build of this machine's own platform (e.g. glibc 2.17) replaces it
    if(NOT AUV_BUILD_TESTS)  # then nothing needs this machine's own FMU libraries
      get_property(_libraries GLOBAL PROPERTY AUV_FMU_LIBRARIES)
      set_target_properties(${_libraries} PROPERTIES EXCLUDE_FROM_ALL TRUE)
    endif()
  else()
    string(PREPEND _report "${AUV_FMI3_PLATFORM}|native|${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}\n")
  endif()
  file(WRITE "${CMAKE_BINARY_DIR}/fmu_platforms.txt" "${_report}")
  if(_missing)
    string(REPLACE ";" "; " _text "${_missing}")
    if(_required)
      message(FATAL_ERROR "FMU platforms missing: ${_text}")
    endif()
    message(NOTICE "FMUs without ${_text}")
  endif()
  if(_cross)
    string(REPLACE ";" ", " _text "${_cross}")
    message(STATUS "FMUs: binaries cross-compiled for ${_text}")
  endif()
  set(AUV_CROSS_PLATFORMS "${_cross}" PARENT_SCOPE)
  set(AUV_NATIVE_IN_ARCHIVES ${_native} PARENT_SCOPE)
endfunction()

function(auv_add_platform_builds)
  if(NOT AUV_CROSS_PLATFORMS)
    return()
  endif()
  include(ExternalProject)
  get_property(_libraries GLOBAL PROPERTY AUV_FMU_LIBRARIES)
  set(_build_type "${CMAKE_BUILD_TYPE}")
  if(NOT _build_type)
    set(_build_type Release)
  endif()
  # one zig cache for every zig platform of this build (zig compiles each target's C++ runtime
  # once into it); AUV_ZIG_CACHE_DIR picks another (zig's own default is ~/.cache/zig)
  set(_zig_cache "")
  if(AUV_ZIG_CACHE_DIR)
    set(_zig_cache "-DAUV_ZIG_CACHE_DIR=${AUV_ZIG_CACHE_DIR}")
  endif()
  foreach(_tuple IN LISTS AUV_CROSS_PLATFORMS)
    auv_platform_field(${_tuple} toolchain _kind)
    auv_platform_field(${_tuple} target _target)
    set(_dir "${CMAKE_CURRENT_BINARY_DIR}/platforms/${_tuple}")
    if(_kind STREQUAL "zig")
      set(_toolchain "-DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/cmake/zig.cmake"
                     "-DAUV_ZIG_TARGET=${_target}" "-DAUV_ZIG=${AUV_PLATFORM_CXX_${_tuple}}" ${_zig_cache})
    else()
      string(REGEX REPLACE "-.*" "" _arch "${_target}")
      set(_toolchain "-DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/cmake/mingw-w64-${_arch}.cmake"
                     "-DAUV_MINGW_CXX=${AUV_PLATFORM_CXX_${_tuple}}")
    endif()
    set(_byproducts "")
    foreach(_lib IN LISTS _libraries)
      _auv_library_file(${_lib} ${_tuple} _file)
      list(APPEND _byproducts "${_dir}/${_file}")
    endforeach()
    ExternalProject_Add(auv_platform_${_tuple}
      SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}"
      BINARY_DIR "${_dir}"
      CMAKE_ARGS ${_toolchain} "-DCMAKE_BUILD_TYPE=${_build_type}"
                 -DAUV_LIBRARY_ONLY=ON "-DAUV_WERROR=${AUV_WERROR}" "-DAUV_BUILD_TESTS=${AUV_BUILD_TESTS}"
                 "-DEigen3_DIR=${Eigen3_DIR}" "-DFMI2_INCLUDE_DIR=${FMI2_INCLUDE_DIR}"
                 "-DFMI3_INCLUDE_DIR=${FMI3_INCLUDE_DIR}"
      INSTALL_COMMAND ""
      BUILD_ALWAYS ON
      BUILD_BYPRODUCTS ${_byproducts})
  endforeach()

  # FMI 2.0 folders that several platforms share (darwin64: x86_64 + arm64) get one universal binary
  if("x86_64-darwin" IN_LIST AUV_CROSS_PLATFORMS AND "aarch64-darwin" IN_LIST AUV_CROSS_PLATFORMS)
    auv_find_lipo(_lipo)
    foreach(_lib IN LISTS _libraries)
      _auv_library_file(${_lib} x86_64-darwin _file)
      set(_out "${CMAKE_CURRENT_BINARY_DIR}/platforms/darwin64/${_file}")
      get_filename_component(_out_dir "${_out}" DIRECTORY)
      add_custom_command(OUTPUT "${_out}"
        COMMAND "${CMAKE_COMMAND}" -E make_directory "${_out_dir}"
        COMMAND "${_lipo}" -create "${CMAKE_CURRENT_BINARY_DIR}/platforms/x86_64-darwin/${_file}"
                "${CMAKE_CURRENT_BINARY_DIR}/platforms/aarch64-darwin/${_file}" -output "${_out}"
        DEPENDS auv_platform_x86_64-darwin auv_platform_aarch64-darwin
                "${CMAKE_CURRENT_BINARY_DIR}/platforms/x86_64-darwin/${_file}"
                "${CMAKE_CURRENT_BINARY_DIR}/platforms/aarch64-darwin/${_file}"
        COMMENT "Universal darwin64 ${_file} (x86_64 + arm64)"
        VERBATIM)
    endforeach()
  endif()
endfunction()

# How a binary was made, for platforms.html: the toolchain with its version.
function(_auv_toolchain_text tuple out)
  if(tuple STREQUAL "native")
    set(${out} "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} (this machine's compiler), C++ runtime linked statically" PARENT_SCOPE)
    return()
  endif()
  auv_platform_field(${tuple} toolchain _kind)
  auv_platform_field(${tuple} target _target)
  set(_exe "${AUV_PLATFORM_CXX_${tuple}}")
  if(_kind STREQUAL "zig")
    execute_process(COMMAND "${_exe}" version OUTPUT_VARIABLE _v OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    set(_text "zig ${_v} (clang, libc++ linked statically), -target ${_target}")
  else()
    execute_process(COMMAND "${_exe}" -dumpfullversion OUTPUT_VARIABLE _v OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    get_filename_component(_name "${_exe}" NAME)
    set(_text "MinGW-w64 ${_name} ${_v} (GCC), libstdc++/libgcc/winpthread linked statically")
  endif()
  set(${out} "${_text}" PARENT_SCOPE)
endfunction()

function(auv_fmu_binaries target version binaries_var depends_var rows_file)
  set(_binaries "")
  set(_depends "")
  set(_rows "")
  set(_platforms "")
  if(AUV_NATIVE_IN_ARCHIVES)
    list(APPEND _platforms native)
  endif()
  list(APPEND _platforms ${AUV_CROSS_PLATFORMS})
  set(_done_fmi2 "")
  foreach(_tuple IN LISTS _platforms)
    _auv_toolchain_text(${_tuple} _how)
    if(_tuple STREQUAL "native")
      if(version STREQUAL "2.0")
        set(_folder "${AUV_FMI2_PLATFORM}")
      else()
        set(_folder "${AUV_FMI3_PLATFORM}")
      endif()
      set(_file "$<TARGET_FILE:${target}>")
      list(APPEND _depends ${target})
      set(_minimum "this machine's system")
      set(_check "the test suite's FMU tests (tests/fmu/) run on it")
      set(_from "${AUV_FMI3_PLATFORM}")
    else()
      auv_platform_field(${_tuple} minimum _minimum)
      auv_platform_field(${_tuple} check _check)
      set(_from "${_tuple}")
      _auv_library_file(${target} ${_tuple} _leaf)
      set(_file "${CMAKE_CURRENT_BINARY_DIR}/platforms/${_tuple}/${_leaf}")
      list(APPEND _depends auv_platform_${_tuple} "${_file}")
      if(version STREQUAL "3.0")
        set(_folder "${_tuple}")
      else()
        auv_platform_field(${_tuple} fmi2 _folder)
        if(_folder STREQUAL "-")
          continue()  # FMI 2.0 names no folder for it (aarch64-linux)
        endif()
        if(_folder IN_LIST _done_fmi2)
          continue()
        endif()
        if(_folder STREQUAL "darwin64" AND "x86_64-darwin" IN_LIST AUV_CROSS_PLATFORMS
           AND "aarch64-darwin" IN_LIST AUV_CROSS_PLATFORMS)
          set(_file "${CMAKE_CURRENT_BINARY_DIR}/platforms/darwin64/${_leaf}")
          set(_from "x86_64-darwin + aarch64-darwin")
          _auv_toolchain_text(x86_64-darwin _how)
          auv_platform_field(aarch64-darwin target _arm)
          string(APPEND _how " and ${_arm}, joined into one universal binary by llvm-lipo -create")
          set(_minimum "macOS 11 Big Sur (Intel and Apple silicon)")
          list(APPEND _depends auv_platform_x86_64-darwin auv_platform_aarch64-darwin "${_file}")
        endif()
      endif()
    endif()
    list(APPEND _done_fmi2 "${_folder}")
    list(APPEND _binaries "${_folder}|${_file}")
    # platforms.html: folder | file | built from | how | minimum | check (no "|" inside the fields)
    string(APPEND _rows "${_folder}|${_file}|${_from}|${_how}|${_minimum}|${_check}\n")
  endforeach()
  file(GENERATE OUTPUT "${rows_file}" CONTENT "${_rows}")
  set(${binaries_var} "${_binaries}" PARENT_SCOPE)
  set(${depends_var} "${_depends}" PARENT_SCOPE)
endfunction()
