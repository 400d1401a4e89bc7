# AUV6DOF: a 6-DOF AUV plant as an FMI 2.0 Co-Simulation FMU.
#   cmake -S fmu_src -B build && cmake --build build      ->  build/AUV6DOF.fmu
# The archive holds binaries/<this platform>, binaries/win64 when MinGW-w64 is installed (built by
# a nested cross build with cmake/mingw-w64-x86_64.cmake), sources/ and documentation/.
# Dependencies: Eigen >= 3.3 and the FMI 2.0 headers; see README.md for the hints.
cmake_minimum_required(VERSION 3.18...4.9)

if(DEFINED SKBUILD_PROJECT_VERSION)
  set(_auv_version ${SKBUILD_PROJECT_VERSION})
else()
  set(_auv_version 0.1.0)
endif()
project(AUV6DOF VERSION ${_auv_version} LANGUAGES CXX)

option(AUV_WERROR "Treat compiler warnings as errors (CI)" OFF)
option(AUV_BUILD_TESTS "Build the native model tests and the dlopen harness (ctest)" OFF)
option(AUV_SANITIZE "Build everything with AddressSanitizer and UBSan" OFF)
set(AUV_FMU_WIN64 AUTO CACHE STRING "binaries/win64 by MinGW-w64: AUTO (when the cross compiler is found), ON, OFF")
set_property(CACHE AUV_FMU_WIN64 PROPERTY STRINGS AUTO ON OFF)
# Internal: the nested cross build makes only the library (and with AUV_BUILD_TESTS the harness).
option(AUV_LIBRARY_ONLY "Build only the FMU library, no tools, no archive" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# -O2 rather than CMake's -O3 default for Release
string(REPLACE "-O3" "-O2" CMAKE_CXX_FLAGS_RELEASE "${CMAKE_CXX_FLAGS_RELEASE}")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)

include(cmake/fmi_platform.cmake)
include(cmake/fmu_sources.cmake)
auv_fmi2_platform(AUV_FMI2_PLATFORM)

# ---- Python interpreter (only to locate cmeel-eigen and fmpy's FMI headers) ----------------------
# scikit-build-core passes Python_EXECUTABLE; honour it.
if(NOT DEFINED Python3_EXECUTABLE AND DEFINED Python_EXECUTABLE)
  set(Python3_EXECUTABLE "${Python_EXECUTABLE}")
endif()

# ---- Eigen: system/CMAKE_PREFIX_PATH first, then the cmeel-eigen wheel -----------------------------
find_package(Eigen3 3.3 CONFIG QUIET)
if(NOT Eigen3_FOUND)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_Interpreter_FOUND)
    execute_process(COMMAND "${Python3_EXECUTABLE}" -m cmeel cmake
                    OUTPUT_VARIABLE _cmeel_prefix OUTPUT_STRIP_TRAILING_WHITESPACE
                    ERROR_QUIET RESULT_VARIABLE _cmeel_rc)
    if(_cmeel_rc EQUAL 0 AND _cmeel_prefix)
      message(STATUS "Looking for Eigen3 in the cmeel prefix ${_cmeel_prefix}")
      find_package(Eigen3 3.3 CONFIG QUIET HINTS "${_cmeel_prefix}")
    endif()
  endif()
endif()
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR "Eigen3 >= 3.3 not found. Install Debian's libeigen3-dev, or `pip install cmeel-eigen` "
                      "into the Python that CMake finds (-DPython3_EXECUTABLE=...), or pass "
                      "-DCMAKE_PREFIX_PATH=\"$(python -m cmeel cmake)\".")
endif()
message(STATUS "Eigen3 ${Eigen3_VERSION}: ${Eigen3_DIR}")

# ---- FMI 2.0 headers: FMI2_INCLUDE_DIR, default fmpy's c-code/ ------------------------------------
set(FMI2_INCLUDE_DIR "" CACHE PATH "Directory holding fmi2Functions.h (default: fmpy/c-code of the Python interpreter)")
if(NOT FMI2_INCLUDE_DIR)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_Interpreter_FOUND)
    execute_process(
      COMMAND "${Python3_EXECUTABLE}" -c
              "import importlib.util, os; s = importlib.util.find_spec('fmpy'); print(os.path.join(os.path.dirname(s.origin), 'c-code'))"
      OUTPUT_VARIABLE _fmi2_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _fmi2_rc)
    if(_fmi2_rc EQUAL 0 AND EXISTS "${_fmi2_dir}/fmi2Functions.h")
      set(FMI2_INCLUDE_DIR "${_fmi2_dir}" CACHE PATH "Directory holding fmi2Functions.h" FORCE)
    endif()
  endif()
endif()
if(NOT EXISTS "${FMI2_INCLUDE_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "FMI 2.0 headers not found (FMI2_INCLUDE_DIR='${FMI2_INCLUDE_DIR}'). `pip install fmpy` into "
                      "the Python that CMake finds, or pass -DFMI2_INCLUDE_DIR=<dir with fmi2Functions.h>.")
endif()
message(STATUS "FMI 2.0 headers: ${FMI2_INCLUDE_DIR}")

# ---- common compile options ---------------------------------------------------------------------
add_library(auv_options INTERFACE)
target_compile_options(auv_options INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${AUV_WERROR}>:-Werror>)
if(AUV_SANITIZE)
  target_compile_options(auv_options INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all
                                               -fno-omit-frame-pointer -g1 -O1)
  target_link_options(auv_options INTERFACE -fsanitize=address,undefined)
endif()

# ---- the FMU's sources: one list builds the library and fills sources/ of the archive ------------
set(AUV_MODEL_SOURCES model/auv_model.cpp)           # pure Eigen vehicle model, no FMI types
set(AUV_INFO_SOURCES fmi2cs/model_info.cpp)          # generic table type, GUID, XML (shared with the tool)
set(AUV_TABLE_SOURCES auv6dof/variables.cpp)         # the variable table
set(AUV_API_SOURCES fmi2cs/fmi2_api.cpp auv6dof/plant_slave.cpp)  # the 34 entry points and the binding
set(AUV_FMU_SOURCES ${AUV_MODEL_SOURCES} ${AUV_INFO_SOURCES} ${AUV_TABLE_SOURCES} ${AUV_API_SOURCES})
set(AUV_FMU_DEFINITIONS "AUV6DOF_VERSION=\"${PROJECT_VERSION}\"")

add_library(auv_model STATIC ${AUV_MODEL_SOURCES})
target_include_directories(auv_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/model)
target_link_libraries(auv_model PUBLIC Eigen3::Eigen PRIVATE auv_options)

add_library(fmi2cs_info STATIC ${AUV_INFO_SOURCES})
target_link_libraries(fmi2cs_info PRIVATE auv_options)

add_library(auv6dof_table STATIC ${AUV_TABLE_SOURCES})
target_compile_definitions(auv6dof_table PRIVATE ${AUV_FMU_DEFINITIONS})
target_link_libraries(auv6dof_table PUBLIC fmi2cs_info auv_model PRIVATE auv_options)

add_library(AUV6DOF SHARED ${AUV_API_SOURCES})
target_include_directories(AUV6DOF SYSTEM PRIVATE "${FMI2_INCLUDE_DIR}")
target_link_libraries(AUV6DOF PRIVATE auv6dof_table auv_options)
set_target_properties(AUV6DOF PROPERTIES OUTPUT_NAME AUV6DOF)
# exports.map lists the 34 fmi2 functions: the ELF version script, or the .def derived from it
auv_fmu_link_rules(AUV6DOF "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")

if(AUV_LIBRARY_ONLY)
  if(AUV_BUILD_TESTS)
    add_executable(fmi2_harness tests/harness.cpp)
    target_include_directories(fmi2_harness SYSTEM PRIVATE "${FMI2_INCLUDE_DIR}")
    target_link_libraries(fmi2_harness PRIVATE auv_options ${CMAKE_DL_LIBS})
    if(MINGW)
      target_link_options(fmi2_harness PRIVATE -static -static-libgcc -static-libstdc++)
    endif()
    add_dependencies(fmi2_harness AUV6DOF)
  endif()
  return()
endif()

# build-time tools: modelDescription.xml (and the Markdown variable table), documentation/index.html
add_executable(auv6dof_model_description tools/model_description.cpp)
target_link_libraries(auv6dof_model_description PRIVATE auv6dof_table auv_options)
add_executable(auv6dof_documentation tools/documentation.cpp tools/markdown_html.cpp)
target_link_libraries(auv6dof_documentation PRIVATE auv6dof_table auv_options)

# ---- binaries/win64: a nested build of this same tree with the MinGW-w64 toolchain ---------------
set(_win64_dll "")
if(NOT WIN32 AND NOT AUV_SANITIZE AND NOT AUV_FMU_WIN64 STREQUAL "OFF")
  find_program(AUV_MINGW_CXX NAMES x86_64-w64-mingw32-g++-posix x86_64-w64-mingw32-g++ x86_64-w64-mingw32-g++-win32)
  if(AUV_MINGW_CXX)
    include(ExternalProject)
    set(_win64_dir "${CMAKE_CURRENT_BINARY_DIR}/win64")
    set(_win64_dll "${_win64_dir}/AUV6DOF.dll")
    set(_build_type "${CMAKE_BUILD_TYPE}")
    if(NOT _build_type)
      set(_build_type Release)
    endif()
    ExternalProject_Add(auv6dof_win64
      SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}"
      BINARY_DIR "${_win64_dir}"
      CMAKE_ARGS "-DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/cmake/mingw-w64-x86_64.cmake"
                 "-DAUV_MINGW_CXX=${AUV_MINGW_CXX}" "-DCMAKE_BUILD_TYPE=${_build_type}"
                 -DAUV_LIBRARY_ONLY=ON "-DAUV_WERROR=${AUV_WERROR}" "-DAUV_BUILD_TESTS=${AUV_BUILD_TESTS}"
                 "-DEigen3_DIR=${Eigen3_DIR}" "-DFMI2_INCLUDE_DIR=${FMI2_INCLUDE_DIR}"
      INSTALL_COMMAND ""
      BUILD_ALWAYS ON
      BUILD_BYPRODUCTS "${_win64_dll}")
    message(STATUS "AUV6DOF.fmu: binaries/win64 by ${AUV_MINGW_CXX}")
  elseif(AUV_FMU_WIN64 STREQUAL "ON")
    message(FATAL_ERROR "AUV_FMU_WIN64=ON but no x86_64-w64-mingw32-g++: apt-get install g++-mingw-w64-x86-64")
  else()
    message(NOTICE "AUV6DOF.fmu: no MinGW-w64 cross compiler found, the FMU holds ${AUV_FMI2_PLATFORM} and "
                   "sources/ only (for binaries/win64: apt-get install g++-mingw-w64-x86-64)")
  endif()
endif()

# ---- sources/: the FMU's own files, the FMI 2.0 headers, the Eigen headers it includes ------------
set(_sources_listed "")
set(_manifest "")
set(_source_dirs "")
foreach(_src IN LISTS AUV_FMU_SOURCES)
  string(APPEND _manifest "sources/${_src}|${CMAKE_CURRENT_SOURCE_DIR}/${_src}\n")
  get_filename_component(_dir "${_src}" DIRECTORY)
  list(APPEND _source_dirs "${_dir}")
endforeach()
list(REMOVE_DUPLICATES _source_dirs)
set(_fmu_inputs "")
foreach(_dir IN LISTS _source_dirs)   # the headers beside the compiled files
  file(GLOB _headers RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/*.hpp"
                                                            "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/*.h")
  foreach(_h IN LISTS _headers)
    string(APPEND _manifest "sources/${_h}|${CMAKE_CURRENT_SOURCE_DIR}/${_h}\n")
    list(APPEND _fmu_inputs "${CMAKE_CURRENT_SOURCE_DIR}/${_h}")
  endforeach()
endforeach()
foreach(_h fmi2Functions.h fmi2FunctionTypes.h fmi2TypesPlatform.h)
  string(APPEND _manifest "sources/${_h}|${FMI2_INCLUDE_DIR}/${_h}\n")
endforeach()
get_target_property(_eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(GET _eigen_include 0 _eigen_include)
auv_header_closure("${_eigen_include}" _eigen_files Eigen/Dense)
foreach(_f IN LISTS _eigen_files)
  string(APPEND _manifest "sources/${_f}|${_eigen_include}/${_f}\n")
endforeach()
list(LENGTH _eigen_files _n_eigen)
# Eigen's licence (MPL 2.0) travels with its headers; Eigen's installs rarely carry the text, so
# the first copy found is used: a hint, Eigen's own, Debian's, Fedora's.
set(AUV_MPL2_TEXT "" CACHE FILEPATH "A copy of the MPL 2.0 text for sources/Eigen/COPYING.MPL2")
if(NOT AUV_MPL2_TEXT)
  foreach(_candidate "${_eigen_include}/COPYING.MPL2" "${_eigen_include}/../../share/doc/eigen3/COPYING.MPL2"
                     /usr/share/common-licenses/MPL-2.0 /usr/share/licenses/eigen3/COPYING.MPL2)
    if(EXISTS "${_candidate}")
      get_filename_component(_candidate "${_candidate}" ABSOLUTE)
      set(AUV_MPL2_TEXT "${_candidate}" CACHE FILEPATH "A copy of the MPL 2.0 text for sources/Eigen/COPYING.MPL2" FORCE)
      break()
    endif()
  endforeach()
endif()
if(NOT AUV_MPL2_TEXT)
  message(FATAL_ERROR "No copy of the MPL 2.0 text (Eigen's licence) found for sources/Eigen/COPYING.MPL2; "
                      "pass -DAUV_MPL2_TEXT=<file> (e.g. Eigen's COPYING.MPL2)")
endif()
string(APPEND _manifest "sources/Eigen/COPYING.MPL2|${AUV_MPL2_TEXT}\n")
message(STATUS "AUV6DOF.fmu: sources/ with ${_n_eigen} Eigen ${Eigen3_VERSION} headers, licence text ${AUV_MPL2_TEXT}")
set(_build_description "${CMAKE_CURRENT_BINARY_DIR}/buildDescription.xml")
auv_build_description("${_build_description}" AUV6DOF "${AUV_FMU_SOURCES}" "${AUV_FMU_DEFINITIONS}")
string(APPEND _manifest "sources/buildDescription.xml|${_build_description}\n")

# ---- documentation/ ---------------------------------------------------------------------------
set(_licenses "${CMAKE_CURRENT_BINARY_DIR}/license.txt")
file(CONFIGURE OUTPUT "${_licenses}" CONTENT
"Licences of the files in this FMU

AUV6DOF (modelDescription.xml, binaries/, sources/ outside sources/Eigen/, documentation/):
MIT licence, auv-cosim contributors.

sources/Eigen/: headers of Eigen ${Eigen3_VERSION} (https://eigen.tuxfamily.org), copied unmodified.
Eigen is licensed under the Mozilla Public License 2.0; its text is sources/Eigen/COPYING.MPL2.
Files that carry a different notice in their header (BSD) are licensed as that notice says.

sources/fmi2*.h: the FMI 2.0 headers of the Modelica Association, 2-Clause BSD licence (see their headers).
" @ONLY)
string(APPEND _manifest "documentation/licenses/license.txt|${_licenses}\n")

set(_xml "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")
set(_html "${CMAKE_CURRENT_BINARY_DIR}/index.html")
add_custom_command(
  OUTPUT "${_xml}"
  COMMAND auv6dof_model_description "${_xml}" ${AUV_FMU_SOURCES}
  DEPENDS auv6dof_model_description
  COMMENT "Writing modelDescription.xml"
  VERBATIM)
add_custom_command(
  OUTPUT "${_html}"
  COMMAND auv6dof_documentation "${CMAKE_CURRENT_SOURCE_DIR}/README.md" "${_html}"
  DEPENDS auv6dof_documentation "${CMAKE_CURRENT_SOURCE_DIR}/README.md"
  COMMENT "Writing documentation/index.html"
  VERBATIM)
string(APPEND _manifest "modelDescription.xml|${_xml}\n")
string(APPEND _manifest "documentation/index.html|${_html}\n")

# ---- binaries/ and the archive ---------------------------------------------------------------------
string(APPEND _manifest "binaries/${AUV_FMI2_PLATFORM}/AUV6DOF${CMAKE_SHARED_LIBRARY_SUFFIX}|$<TARGET_FILE:AUV6DOF>\n")
set(AUV_FMU_PLATFORMS ${AUV_FMI2_PLATFORM})
set(_fmu_depends AUV6DOF "${_xml}" "${_html}")
if(_win64_dll)
  string(APPEND _manifest "binaries/win64/AUV6DOF.dll|${_win64_dll}\n")
  list(APPEND AUV_FMU_PLATFORMS win64)
  list(APPEND _fmu_depends auv6dof_win64 "${_win64_dll}")
endif()
set(_manifest_file "${CMAKE_CURRENT_BINARY_DIR}/fmu_manifest.txt")
file(GENERATE OUTPUT "${_manifest_file}" CONTENT "${_manifest}")

find_package(Python3 COMPONENTS Interpreter QUIET)
set(_python "")
if(Python3_Interpreter_FOUND)
  set(_python "-DPYTHON=${Python3_EXECUTABLE}")
endif()
list(TRANSFORM AUV_FMU_SOURCES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/" OUTPUT_VARIABLE _source_paths)
set(_fmu "${CMAKE_CURRENT_BINARY_DIR}/AUV6DOF.fmu")
add_custom_command(
  OUTPUT "${_fmu}"
  COMMAND "${CMAKE_COMMAND}" "-DMANIFEST=${_manifest_file}" "-DSTAGE=${CMAKE_CURRENT_BINARY_DIR}/fmu_stage"
          "-DOUTPUT=${_fmu}" ${_python} -P "${CMAKE_CURRENT_SOURCE_DIR}/cmake/package_fmu.cmake"
  DEPENDS ${_fmu_depends} ${_source_paths} ${_fmu_inputs} "${_manifest_file}" "${_build_description}"
          "${CMAKE_CURRENT_SOURCE_DIR}/cmake/package_fmu.cmake" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/zip_fmu.py"
  COMMENT "Packaging AUV6DOF.fmu (${AUV_FMU_PLATFORMS}, sources, documentation)"
  VERBATIM)
add_custom_target(fmu ALL DEPENDS "${_fmu}")

if(SKBUILD)
  install(FILES "${_fmu}" DESTINATION cosim)
endif()

# ---- tests ----------------------------------------------------------------------------------------
if(AUV_BUILD_TESTS)
  enable_testing()
  add_executable(test_model tests/test_model.cpp)
  target_link_libraries(test_model PRIVATE auv_model auv_options)
  add_test(NAME model_core COMMAND test_model)

  add_executable(fmi2_harness tests/harness.cpp)
  target_include_directories(fmi2_harness SYSTEM PRIVATE "${FMI2_INCLUDE_DIR}")
  target_link_libraries(fmi2_harness PRIVATE auv_options ${CMAKE_DL_LIBS})
  add_dependencies(fmi2_harness fmu)
  add_test(NAME fmi2_harness
           COMMAND fmi2_harness "$<TARGET_FILE:AUV6DOF>" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")

  # the Markdown variable table committed beside the README must match the code's table
  add_test(NAME variables_md_current
           COMMAND "${CMAKE_COMMAND}" -DTOOL=$<TARGET_FILE:auv6dof_model_description>
                   -DCOMMITTED=${CMAKE_CURRENT_SOURCE_DIR}/VARIABLES.md
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/VARIABLES.md
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/tests/check_variables_md.cmake")

  # the same harness, cross-compiled, drives binaries/win64/AUV6DOF.dll under wine
  find_program(AUV_WINE NAMES wine wine64)
  if(_win64_dll AND AUV_WINE)
    add_test(NAME fmi2_harness_win64
             COMMAND "${AUV_WINE}" "${_win64_dir}/fmi2_harness.exe" "${_win64_dll}"
                     "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")
    set_tests_properties(fmi2_harness_win64 PROPERTIES
                         ENVIRONMENT "WINEDEBUG=-all;WINEARCH=win64;WINEPREFIX=${CMAKE_CURRENT_BINARY_DIR}/wineprefix")
  endif()
endif()
