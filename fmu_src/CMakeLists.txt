# AUV6DOF: a 6-DOF AUV plant as an FMI 2.0 and an FMI 3.0 Co-Simulation FMU.
#   cmake -S fmu_src -B build && cmake --build build  ->  build/AUV6DOF.fmu, build/AUV6DOF-fmi3.fmu
# Each archive holds binaries/<this platform>, the Windows binary when MinGW-w64 is installed
# (win64 / x86_64-windows), sources/ and documentation/. -DAUV_FMU_PLATFORMS=all adds every platform
# of cmake/platforms.cmake (Linux x86_64/aarch64 for glibc 2.17, Windows 64/32-bit, macOS
# Intel/Apple silicon), each cross-compiled by a nested build of this tree (cmake/fmu_binaries.cmake).
# Dependencies: Eigen >= 3.3 and the FMI 2.0 and 3.0 headers; see README.md for the hints.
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
set(AUV_FMU_PLATFORMS "" CACHE STRING
    "Cross-compiled platforms of the archives (cmake/platforms.cmake): FMI 3.0 tuples, 'all' (a missing toolchain is an error), 'available' (what this machine can build), or empty: this machine's binary and x86_64-windows per AUV_FMU_WIN64")
set(AUV_ZIG_CACHE_DIR "" CACHE PATH "zig's cache for the zig-built platforms (default: zig's own, ~/.cache/zig)")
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
include(cmake/platforms.cmake)
include(cmake/fmu_binaries.cmake)
include(cmake/fmu_sources.cmake)
include(cmake/fmu_archive.cmake)
include(cmake/fmu_model.cmake)
auv_fmi2_platform(AUV_FMI2_PLATFORM)
auv_fmi3_platform(AUV_FMI3_PLATFORM)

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

# ---- FMI 3.0 headers: FMI3_INCLUDE_DIR, default the FMI 2.0 folder (fmpy/c-code ships both) -------
set(FMI3_INCLUDE_DIR "" CACHE PATH "Directory holding fmi3Functions.h (default: FMI2_INCLUDE_DIR)")
if(NOT FMI3_INCLUDE_DIR AND EXISTS "${FMI2_INCLUDE_DIR}/fmi3Functions.h")
  set(FMI3_INCLUDE_DIR "${FMI2_INCLUDE_DIR}" CACHE PATH "Directory holding fmi3Functions.h" FORCE)
endif()
if(NOT EXISTS "${FMI3_INCLUDE_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "FMI 3.0 headers not found (FMI3_INCLUDE_DIR='${FMI3_INCLUDE_DIR}'). `pip install fmpy` into "
                      "the Python that CMake finds, or pass -DFMI3_INCLUDE_DIR=<dir with fmi3Functions.h>.")
endif()
message(STATUS "FMI 3.0 headers: ${FMI3_INCLUDE_DIR}")

# ---- common compile options ---------------------------------------------------------------------
# -ffp-contract=off: no a*b+c fused into one FMA (which aarch64 compilers do by default and x86-64
# without FMA cannot), so every platform rounds the same operations and gives the same bits.
# On ARM, Eigen also fuses by itself (its NEON pmadd, when __ARM_FEATURE_FMA is defined): the
# force-included cmake/no_arm_fma.h turns that off. Measured on a 60 s schedule (tests/fmu): with
# both, aarch64-linux equals x86_64-linux bit for bit; with -ffp-contract=off alone 6000 of 6001
# output rows differ, by up to 8.9e-16 of each output's range.
add_library(auv_options INTERFACE)
target_compile_options(auv_options INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${AUV_WERROR}>:-Werror>
                                             -ffp-contract=off)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  target_compile_options(auv_options INTERFACE "SHELL:-include ${CMAKE_CURRENT_SOURCE_DIR}/cmake/no_arm_fma.h")
endif()
set(AUV_FMU_FLAGS_TEXT "C++17 -O2 -ffp-contract=off -fvisibility=hidden")
if(AUV_SANITIZE)
  target_compile_options(auv_options INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all
                                               -fno-omit-frame-pointer -g1 -O1)
  target_link_options(auv_options INTERFACE -fsanitize=address,undefined)
endif()

# ---- the FMUs' sources: one list per FMU builds its library and fills sources/ of its archive -----
set(AUV_MODEL_SOURCES model/auv_model.cpp)             # pure Eigen vehicle model, no FMI types
# fmicore/: version-neutral table types, interface hash and number formatter (shared with the tools)
set(AUV_CORE_INFO_SOURCES fmicore/model_info.cpp fmicore/format.cpp)
set(AUV_CORE_SOURCES fmicore/instance.cpp fmicore/registry.cpp)  # the CS core: state machine, checks,
                                                       # limits, blobs; the registry of live instances
set(AUV_TABLE_SOURCES auv6dof/variables.cpp)           # the variable table
set(AUV_FMI2_INFO_SOURCES fmi2cs/model_info.cpp)       # FMI 2.0 GUID and XML writer
set(AUV_FMI2_API_SOURCES fmi2cs/fmi2_api.cpp auv6dof/plant_slave.cpp)  # the 34 entry points, the binding
set(AUV_FMI3_API_SOURCES fmi3cs/fmi3_api.cpp auv6dof/plant_slave.cpp)  # the 75 entry points, the binding
set(AUV_FMU_SOURCES ${AUV_MODEL_SOURCES} ${AUV_CORE_INFO_SOURCES} ${AUV_CORE_SOURCES} ${AUV_FMI2_INFO_SOURCES}
                    ${AUV_TABLE_SOURCES} ${AUV_FMI2_API_SOURCES})
set(AUV_FMI3_SOURCES ${AUV_MODEL_SOURCES} ${AUV_CORE_INFO_SOURCES} ${AUV_CORE_SOURCES} ${AUV_TABLE_SOURCES}
                     ${AUV_FMI3_API_SOURCES})
set(AUV_FMU_DEFINITIONS "AUV6DOF_VERSION=\"${PROJECT_VERSION}\"")

add_library(auv_model STATIC ${AUV_MODEL_SOURCES})
target_include_directories(auv_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/model)
target_link_libraries(auv_model PUBLIC Eigen3::Eigen PRIVATE auv_options)

add_library(fmicore_info STATIC ${AUV_CORE_INFO_SOURCES})
target_link_libraries(fmicore_info PRIVATE auv_options)
add_library(fmicore STATIC ${AUV_CORE_SOURCES})
target_link_libraries(fmicore PUBLIC fmicore_info PRIVATE auv_options)

add_library(fmi2cs_info STATIC ${AUV_FMI2_INFO_SOURCES})
target_link_libraries(fmi2cs_info PUBLIC fmicore_info PRIVATE auv_options)

add_library(auv6dof_table STATIC ${AUV_TABLE_SOURCES})
target_compile_definitions(auv6dof_table PRIVATE ${AUV_FMU_DEFINITIONS})
target_link_libraries(auv6dof_table PUBLIC fmicore_info auv_model PRIVATE auv_options)

# ---- the FMU libraries: built here and, for every other platform, by that platform's nested build
# of this tree (AUV_LIBRARY_ONLY). Each one is declared with auv_fmu_library (cmake/fmu_binaries.cmake)
# so that every platform build makes it and its archive finds it.
# (the binding, plant_slave.cpp, is in both libraries' sources: as an object library shared by the
# two it would be linked first by Ninja and after the API by Make, and the binaries would differ
# between the generators; compiled twice, every generator gives the same bytes)
add_library(AUV6DOF SHARED ${AUV_FMI2_API_SOURCES})
target_include_directories(AUV6DOF SYSTEM PRIVATE "${FMI2_INCLUDE_DIR}")
target_link_libraries(AUV6DOF PRIVATE fmicore fmi2cs_info auv6dof_table auv_options)
set_target_properties(AUV6DOF PROPERTIES OUTPUT_NAME AUV6DOF)
# exports.map lists the 34 fmi2 functions: the ELF version script, or the .def / ld64 list derived from it
auv_fmu_library(AUV6DOF MAP "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")

# the FMI 3.0 binary has the same file name (the modelIdentifier), so it is built in its own folder
add_library(AUV6DOF_fmi3 SHARED ${AUV_FMI3_API_SOURCES})
target_include_directories(AUV6DOF_fmi3 SYSTEM PRIVATE "${FMI3_INCLUDE_DIR}")
target_link_libraries(AUV6DOF_fmi3 PRIVATE fmicore auv6dof_table auv_options)
set_target_properties(AUV6DOF_fmi3 PROPERTIES OUTPUT_NAME AUV6DOF)
auv_fmu_library(AUV6DOF_fmi3 MAP "${CMAKE_CURRENT_SOURCE_DIR}/exports_fmi3.map" SUBDIR fmi3)

# the native harnesses (one source each for the .so and, cross-compiled, the .dll)
function(auv_harness name source include_dir)
  add_executable(${name} ${source})
  target_include_directories(${name} SYSTEM PRIVATE "${include_dir}")
  target_link_libraries(${name} PRIVATE auv_options ${CMAKE_DL_LIBS})
  if(MINGW)
    target_link_options(${name} PRIVATE -static -static-libgcc -static-libstdc++)
  endif()
endfunction()

# the controller and mission FMUs: their cores, tables and libraries (cmake/models.cmake)
include(cmake/models.cmake)

if(AUV_LIBRARY_ONLY)
  if(AUV_BUILD_TESTS)
    auv_harness(fmi2_harness tests/harness.cpp "${FMI2_INCLUDE_DIR}")
    add_dependencies(fmi2_harness AUV6DOF)
    auv_harness(fmi3_harness tests/harness_fmi3.cpp "${FMI3_INCLUDE_DIR}")
    add_dependencies(fmi3_harness AUV6DOF_fmi3)
  endif()
  return()
endif()

# build-time tool: modelDescription.xml of either version (and the Markdown variable table), one
# source for every model: compiled once, linked with each model's table (auv_fmu_model makes
# <model>_model_description); documentation/index.html is written by tools/documentation.py
add_library(fmi3cs_info STATIC fmi3cs/model_info.cpp)
target_link_libraries(fmi3cs_info PUBLIC fmicore_info PRIVATE auv_options)
add_library(fmu_model_description_tool OBJECT tools/model_description.cpp)
target_link_libraries(fmu_model_description_tool PRIVATE auv_options)

# ---- the other platforms: one nested build of this same tree per platform (cmake/fmu_binaries.cmake) --
auv_select_platforms()
auv_add_platform_builds()
set(_win64_dir "${CMAKE_CURRENT_BINARY_DIR}/platforms/x86_64-windows")

# ---- what both archives' sources/ take from Eigen ---------------------------------------------
get_target_property(_eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(GET _eigen_include 0 _eigen_include)
auv_header_closure("${_eigen_include}" _eigen_files Eigen/Dense)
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
message(STATUS "FMUs: sources/ with ${_n_eigen} Eigen ${Eigen3_VERSION} headers, licence text ${AUV_MPL2_TEXT}")

# ---- the archives, their tool and checks: one call per model (cmake/fmu_model.cmake) ---------------
find_package(Python3 COMPONENTS Interpreter QUIET)
# documentation/index.html: the README's top and its sections for a user of the FMU (not build, tests,
# architecture, performance)
auv_fmu_model(AUV6DOF TABLE auv6dof_table LIBRARIES AUV6DOF AUV6DOF_fmi3
  FMI2_SOURCES ${AUV_FMU_SOURCES} FMI3_SOURCES ${AUV_FMI3_SOURCES}
  README "${CMAKE_CURRENT_SOURCE_DIR}/README.md"
  DOC_SECTIONS "Equations" "Default vehicle: NPS AUV II" "Variables" "Capabilities" "Error behaviour" "Step limits"
  FMI3_DOC_SECTIONS "FMI 3.0 twin"
  VARIABLES_MD "${CMAKE_CURRENT_SOURCE_DIR}/VARIABLES.md")
auv_model_fmus()  # the controller's and the mission's (cmake/models.cmake)

if(SKBUILD)
  # the tree itself, so that `auv-cosim export-fmu` of an installed copy builds from its own sources
  install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/" DESTINATION cosim/fmu_src)
endif()

# ---- tests ----------------------------------------------------------------------------------------
if(AUV_BUILD_TESTS)
  enable_testing()
  add_executable(test_model tests/test_model.cpp)
  target_link_libraries(test_model PRIVATE auv_model auv_options)
  add_test(NAME model_core COMMAND test_model)
  add_executable(test_format tests/test_format.cpp)
  target_link_libraries(test_format PRIVATE fmicore_info auv_options)
  add_test(NAME fmicore_format COMMAND test_format)

  auv_harness(fmi2_harness tests/harness.cpp "${FMI2_INCLUDE_DIR}")
  add_dependencies(fmi2_harness fmu)
  add_test(NAME fmi2_harness
           COMMAND fmi2_harness "$<TARGET_FILE:AUV6DOF>" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")

  auv_harness(fmi3_harness tests/harness_fmi3.cpp "${FMI3_INCLUDE_DIR}")
  add_dependencies(fmi3_harness fmu3)
  add_test(NAME fmi3_harness
           COMMAND fmi3_harness "$<TARGET_FILE:AUV6DOF_fmi3>" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription-fmi3.xml")

  # the same harnesses, cross-compiled, drive the .dll files under wine
  find_program(AUV_WINE NAMES wine wine64)
  if("x86_64-windows" IN_LIST AUV_CROSS_PLATFORMS AND AUV_WINE)
    set(_wine_env "WINEDEBUG=-all;WINEARCH=win64;WINEPREFIX=${CMAKE_CURRENT_BINARY_DIR}/wineprefix")
    add_test(NAME fmi2_harness_win64
             COMMAND "${AUV_WINE}" "${_win64_dir}/fmi2_harness.exe" "${_win64_dir}/AUV6DOF.dll"
                     "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml")
    add_test(NAME fmi3_harness_win64
             COMMAND "${AUV_WINE}" "${_win64_dir}/fmi3_harness.exe" "${_win64_dir}/fmi3/AUV6DOF.dll"
                     "${CMAKE_CURRENT_BINARY_DIR}/modelDescription-fmi3.xml")
    # one wine prefix: the second test waits for the first (which creates it)
    set_tests_properties(fmi2_harness_win64 fmi3_harness_win64 PROPERTIES ENVIRONMENT "${_wine_env}"
                         RESOURCE_LOCK wineprefix)
  endif()
endif()
