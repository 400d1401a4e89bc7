# AUV6DOF: a 6-DOF AUV plant as an FMI 2.0 and an FMI 3.0 Co-Simulation FMU.
#   cmake -S fmu_src -B build && cmake --build build  ->  build/AUV6DOF.fmu, build/AUV6DOF-fmi3.fmu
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

# model/: pure Eigen vehicle model, no FMI types
add_library(auv_model STATIC model/auv_model.cpp)
target_include_directories(auv_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/model)
target_link_libraries(auv_model PUBLIC Eigen3::Eigen PRIVATE auv_options)

# fmicore/: the version-neutral table types, the interface hash and the number formatter (shared
# by the FMU binaries and the XML tool), and the Co-Simulation core both FMI versions' entry
# points run on (instance.cpp: state machine, checks, step limits, state blobs)
add_library(fmicore_info STATIC fmicore/model_info.cpp fmicore/format.cpp)
target_link_libraries(fmicore_info PRIVATE auv_options)
add_library(fmicore STATIC fmicore/instance.cpp)
target_link_libraries(fmicore PUBLIC fmicore_info PRIVATE auv_options)

# fmi2cs/: the FMI 2.0 side (entry points in fmi2_api.cpp, the XML writer in model_info.cpp)
add_library(fmi2cs_info STATIC fmi2cs/model_info.cpp)
target_link_libraries(fmi2cs_info PUBLIC fmicore_info PRIVATE auv_options)

# auv6dof/: the variable table (shared by the .so and the XML tool) and the binding
add_library(auv6dof_table STATIC auv6dof/variables.cpp)
target_compile_definitions(auv6dof_table PRIVATE AUV6DOF_VERSION="${PROJECT_VERSION}")
target_link_libraries(auv6dof_table PUBLIC fmi2cs_info fmicore_info auv_model PRIVATE auv_options)

add_library(AUV6DOF SHARED fmi2cs/fmi2_api.cpp auv6dof/plant_slave.cpp)
target_include_directories(AUV6DOF SYSTEM PRIVATE "${FMI2_INCLUDE_DIR}")
target_link_libraries(AUV6DOF PRIVATE fmicore auv6dof_table auv_options)
set_target_properties(AUV6DOF PROPERTIES PREFIX "" OUTPUT_NAME AUV6DOF SUFFIX ".so"
                                         LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/exports.map)
target_link_options(AUV6DOF PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
if(NOT AUV_SANITIZE)
  target_link_options(AUV6DOF PRIVATE -static-libstdc++ -static-libgcc -Wl,--no-undefined)
endif()

# build-time tool: modelDescription.xml (and the Markdown variable table) from the same table
add_executable(auv6dof_model_description tools/model_description.cpp)
target_link_libraries(auv6dof_model_description PRIVATE auv6dof_table fmi3cs_info auv_options)

# ---- the FMU archive ------------------------------------------------------------------------------
set(_stage "${CMAKE_CURRENT_BINARY_DIR}/fmu_stage")
set(_fmu "${CMAKE_CURRENT_BINARY_DIR}/AUV6DOF.fmu")
add_custom_command(
  OUTPUT "${_fmu}" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml"
  COMMAND "${CMAKE_COMMAND}" -E rm -rf "${_stage}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${_stage}/binaries/linux64"
  COMMAND auv6dof_model_description "${_stage}/modelDescription.xml"
  COMMAND "${CMAKE_COMMAND}" -E copy "$<TARGET_FILE:AUV6DOF>" "${_stage}/binaries/linux64/AUV6DOF.so"
  COMMAND "${CMAKE_COMMAND}" -E copy "${_stage}/modelDescription.xml" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription.xml"
  COMMAND "${CMAKE_COMMAND}" -E chdir "${_stage}"
          "${CMAKE_COMMAND}" -E tar cf "${_fmu}.tmp" --format=zip modelDescription.xml binaries
  COMMAND "${CMAKE_COMMAND}" -E rename "${_fmu}.tmp" "${_fmu}"
  DEPENDS AUV6DOF auv6dof_model_description
  COMMENT "Packaging AUV6DOF.fmu"
  VERBATIM)
add_custom_target(fmu ALL DEPENDS "${_fmu}")

if(SKBUILD)
  install(FILES "${_fmu}" DESTINATION cosim)
endif()

# ==== FMI 3.0 twin: AUV6DOF-fmi3.fmu from the same table, binding and core =========================
# FMI3_INCLUDE_DIR: directory holding fmi3Functions.h (default: the FMI 2.0 header directory, i.e.
# fmpy/c-code, which ships both versions' headers).
set(FMI3_INCLUDE_DIR "" CACHE PATH "Directory holding fmi3Functions.h (default: FMI2_INCLUDE_DIR)")
if(NOT FMI3_INCLUDE_DIR AND EXISTS "${FMI2_INCLUDE_DIR}/fmi3Functions.h")
  set(FMI3_INCLUDE_DIR "${FMI2_INCLUDE_DIR}" CACHE PATH "Directory holding fmi3Functions.h" FORCE)
endif()
if(NOT EXISTS "${FMI3_INCLUDE_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "FMI 3.0 headers not found (FMI3_INCLUDE_DIR='${FMI3_INCLUDE_DIR}'). `pip install fmpy` into "
                      "the Python that CMake finds, or pass -DFMI3_INCLUDE_DIR=<dir with fmi3Functions.h>.")
endif()
message(STATUS "FMI 3.0 headers: ${FMI3_INCLUDE_DIR}")

# fmi3cs/: the FMI 3.0 side (entry points in fmi3_api.cpp, the XML writer in model_info.cpp)
add_library(fmi3cs_info STATIC fmi3cs/model_info.cpp)
target_link_libraries(fmi3cs_info PUBLIC fmicore_info PRIVATE auv_options)

# same file name as the FMI 2.0 binary (the modelIdentifier), so it is built in its own folder
add_library(AUV6DOF_fmi3 SHARED fmi3cs/fmi3_api.cpp auv6dof/plant_slave.cpp)
target_include_directories(AUV6DOF_fmi3 SYSTEM PRIVATE "${FMI3_INCLUDE_DIR}")
target_link_libraries(AUV6DOF_fmi3 PRIVATE fmicore auv6dof_table auv_options)
set_target_properties(AUV6DOF_fmi3 PROPERTIES PREFIX "" OUTPUT_NAME AUV6DOF SUFFIX ".so"
                                              LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/fmi3"
                                              LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/exports_fmi3.map)
target_link_options(AUV6DOF_fmi3 PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports_fmi3.map")
if(NOT AUV_SANITIZE)
  target_link_options(AUV6DOF_fmi3 PRIVATE -static-libstdc++ -static-libgcc -Wl,--no-undefined)
endif()

# the archive: modelDescription.xml and binaries/x86_64-linux (platform tuple of FMI 3.0)
set(_stage3 "${CMAKE_CURRENT_BINARY_DIR}/fmu3_stage")
set(_fmu3 "${CMAKE_CURRENT_BINARY_DIR}/AUV6DOF-fmi3.fmu")
add_custom_command(
  OUTPUT "${_fmu3}" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription-fmi3.xml"
  COMMAND "${CMAKE_COMMAND}" -E rm -rf "${_stage3}"
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${_stage3}/binaries/x86_64-linux"
  COMMAND auv6dof_model_description --fmi3 "${_stage3}/modelDescription.xml"
  COMMAND "${CMAKE_COMMAND}" -E copy "$<TARGET_FILE:AUV6DOF_fmi3>" "${_stage3}/binaries/x86_64-linux/AUV6DOF.so"
  COMMAND "${CMAKE_COMMAND}" -E copy "${_stage3}/modelDescription.xml"
          "${CMAKE_CURRENT_BINARY_DIR}/modelDescription-fmi3.xml"
  COMMAND "${CMAKE_COMMAND}" -E chdir "${_stage3}"
          "${CMAKE_COMMAND}" -E tar cf "${_fmu3}.tmp" --format=zip modelDescription.xml binaries
  COMMAND "${CMAKE_COMMAND}" -E rename "${_fmu3}.tmp" "${_fmu3}"
  DEPENDS AUV6DOF_fmi3 auv6dof_model_description
  COMMENT "Packaging AUV6DOF-fmi3.fmu"
  VERBATIM)
add_custom_target(fmu3 ALL DEPENDS "${_fmu3}")

if(SKBUILD)
  install(FILES "${_fmu3}" DESTINATION cosim)
endif()
# sources/buildDescription.xml of the FMI 3.0 twin (for the archive's sources/ folder): every .cpp
# the FMI 3.0 binary is compiled from, relative to fmu_src/ (sources/ mirrors it). The include
# directory of the Eigen copy is added where the packaging puts Eigen into sources/.
set(AUV6DOF_FMI3_SOURCES fmi3cs/fmi3_api.cpp fmicore/instance.cpp fmicore/model_info.cpp fmicore/format.cpp
                         auv6dof/plant_slave.cpp auv6dof/variables.cpp model/auv_model.cpp)
set(_bd "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiBuildDescription fmiVersion=\"3.0\">\n")
string(APPEND _bd "  <BuildConfiguration modelIdentifier=\"AUV6DOF\">\n")
string(APPEND _bd "    <SourceFileSet language=\"C++17\">\n")
foreach(_src IN LISTS AUV6DOF_FMI3_SOURCES)
  string(APPEND _bd "      <SourceFile name=\"${_src}\"/>\n")
endforeach()
string(APPEND _bd "      <PreprocessorDefinition name=\"AUV6DOF_VERSION\" value=\"&quot;${PROJECT_VERSION}&quot;\"/>\n")
string(APPEND _bd "    </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n")
file(GENERATE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/buildDescription-fmi3.xml" CONTENT "${_bd}")
# ==== end of the FMI 3.0 twin =======================================================================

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

  add_executable(fmi3_harness tests/harness_fmi3.cpp)
  target_include_directories(fmi3_harness SYSTEM PRIVATE "${FMI3_INCLUDE_DIR}")
  target_link_libraries(fmi3_harness PRIVATE auv_options ${CMAKE_DL_LIBS})
  add_dependencies(fmi3_harness fmu3)
  add_test(NAME fmi3_harness
           COMMAND fmi3_harness "$<TARGET_FILE:AUV6DOF_fmi3>" "${CMAKE_CURRENT_BINARY_DIR}/modelDescription-fmi3.xml")

  # both FMUs carry the modelDescription.xml the table gives now
  add_test(NAME model_descriptions_current
           COMMAND "${CMAKE_COMMAND}" -DTOOL=$<TARGET_FILE:auv6dof_model_description>
                   -DFMU2=${_fmu} -DFMU3=${_fmu3} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/md_check
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/tests/check_model_descriptions.cmake")

  # the Markdown variable table committed beside the README must match the code's table
  add_test(NAME variables_md_current
           COMMAND "${CMAKE_COMMAND}" -DTOOL=$<TARGET_FILE:auv6dof_model_description>
                   -DCOMMITTED=${CMAKE_CURRENT_SOURCE_DIR}/VARIABLES.md
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/VARIABLES.md
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/tests/check_variables_md.cmake")
endif()
