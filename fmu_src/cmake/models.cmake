# The controller and mission FMUs (AUVController, AUVMission; FMI 2.0 and FMI 3.0 each) on the
# plant's core, packaging and documentation generation. Two parts, so that the plant's
# CMakeLists.txt takes them with one line each:
#
#   include(cmake/models.cmake)   before the library-only return: the model cores, tables and the
#                                 FMU libraries of both versions, declared with auv_fmu_library
#                                 like the plant's, so every platform's nested build makes them
#                                 in the same configure as the plant's (cmake/fmu_binaries.cmake)
#   auv_model_fmus()              after the plant's archives: each model's tool, archives,
#                                 installation and checks (auv_fmu_model, as for the plant) and
#                                 the native tests of the cores
#
# Like everything of the tree, the cores are compiled without floating-point contraction
# (auv_options: -ffp-contract=off, and no_arm_fma.h on ARM): a fused multiply-add rounds once where
# the Python controllers round twice, so the FMUs would not give the Python results bit for bit.

set(AUV_MODELS AUVController AUVMission)
set(AUV_AUVController_DIR auvcontroller)
set(AUV_AUVController_CORE controller/fnn_controller.cpp)
set(AUV_AUVController_BINDING auvcontroller/controller_slave.cpp)
set(AUV_AUVController_README controller/README.md)
set(AUV_AUVMission_DIR auvmission)
set(AUV_AUVMission_CORE mission/mission.cpp)
set(AUV_AUVMission_BINDING auvmission/mission_slave.cpp)
set(AUV_AUVMission_README mission/README.md)
# the README sections that go into documentation/index.html (its top always does; the section
# "FMI 3.0" on the FMI 3.0 page only)
set(AUV_MODEL_DOC_SECTIONS "FMU interface" "Parameters" "Error behaviour")

add_library(fmicore_table STATIC fmicore/table_slave.cpp)
target_link_libraries(fmicore_table PRIVATE auv_options)

# the entry points know no model (they reach it through fmicore::model_info() and create_slave()):
# compiled once for both models
add_library(auv_models_fmi2_api OBJECT fmi2cs/fmi2_api.cpp)
target_include_directories(auv_models_fmi2_api SYSTEM PRIVATE "${FMI2_INCLUDE_DIR}")
target_link_libraries(auv_models_fmi2_api PRIVATE auv_options)
add_library(auv_models_fmi3_api OBJECT fmi3cs/fmi3_api.cpp)
target_include_directories(auv_models_fmi3_api SYSTEM PRIVATE "${FMI3_INCLUDE_DIR}")
target_link_libraries(auv_models_fmi3_api PRIVATE auv_options)

foreach(_model IN LISTS AUV_MODELS)
  set(_dir ${AUV_${_model}_DIR})
  add_library(${_dir}_core STATIC ${AUV_${_model}_CORE})
  target_link_libraries(${_dir}_core PUBLIC fmicore_info PRIVATE auv_options)
  add_library(${_dir}_table STATIC ${_dir}/variables.cpp)
  target_compile_definitions(${_dir}_table PRIVATE ${AUV_FMU_DEFINITIONS})
  target_link_libraries(${_dir}_table PUBLIC fmicore_info ${_dir}_core PRIVATE auv_options)
  # what builds the library and fills sources/ of the archives
  set(AUV_${_model}_FMI2_SOURCES ${AUV_${_model}_CORE} ${AUV_CORE_INFO_SOURCES} ${AUV_CORE_SOURCES}
      fmicore/table_slave.cpp ${AUV_FMI2_INFO_SOURCES} ${_dir}/variables.cpp fmi2cs/fmi2_api.cpp
      ${AUV_${_model}_BINDING})
  set(AUV_${_model}_FMI3_SOURCES ${AUV_${_model}_CORE} ${AUV_CORE_INFO_SOURCES} ${AUV_CORE_SOURCES}
      fmicore/table_slave.cpp ${_dir}/variables.cpp fmi3cs/fmi3_api.cpp ${AUV_${_model}_BINDING})

  # the binding, compiled once for both versions' libraries
  add_library(${_dir}_binding OBJECT ${AUV_${_model}_BINDING})
  target_link_libraries(${_dir}_binding PRIVATE auv_options)
  add_library(${_model} SHARED $<TARGET_OBJECTS:auv_models_fmi2_api> $<TARGET_OBJECTS:${_dir}_binding>)
  target_link_libraries(${_model} PRIVATE fmicore fmicore_table ${_dir}_table auv_options)
  set_target_properties(${_model} PROPERTIES OUTPUT_NAME ${_model})
  auv_fmu_library(${_model} MAP "${CMAKE_CURRENT_SOURCE_DIR}/exports.map" SUBDIR ${_model})

  add_library(${_model}_fmi3 SHARED $<TARGET_OBJECTS:auv_models_fmi3_api> $<TARGET_OBJECTS:${_dir}_binding>)
  target_link_libraries(${_model}_fmi3 PRIVATE fmicore fmicore_table ${_dir}_table auv_options)
  set_target_properties(${_model}_fmi3 PROPERTIES OUTPUT_NAME ${_model})
  auv_fmu_library(${_model}_fmi3 MAP "${CMAKE_CURRENT_SOURCE_DIR}/exports_fmi3.map" SUBDIR ${_model}/fmi3)
endforeach()

function(auv_model_fmus)
  foreach(_model IN LISTS AUV_MODELS)
    set(_dir ${AUV_${_model}_DIR})
    auv_fmu_model(${_model} TABLE ${_dir}_table LIBRARIES ${_model} ${_model}_fmi3
      FMI2_SOURCES ${AUV_${_model}_FMI2_SOURCES} FMI3_SOURCES ${AUV_${_model}_FMI3_SOURCES}
      README "${CMAKE_CURRENT_SOURCE_DIR}/${AUV_${_model}_README}"
      DOC_SECTIONS ${AUV_MODEL_DOC_SECTIONS} FMI3_DOC_SECTIONS "FMI 3.0"
      VARIABLES_MD "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/VARIABLES.md")
  endforeach()
  if(AUV_BUILD_TESTS)
    add_executable(test_controller tests/test_controller.cpp)
    target_link_libraries(test_controller PRIVATE auvcontroller_core auv_options)
    add_test(NAME controller_core COMMAND test_controller)
    add_executable(test_mission tests/test_mission.cpp)
    target_link_libraries(test_mission PRIVATE auvmission_core auv_options)
    add_test(NAME mission_core COMMAND test_mission)
  endif()
endfunction()
