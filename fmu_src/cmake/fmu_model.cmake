# Everything of one FMU model after its libraries, the same for every model of the project (the
# plant AUV6DOF, AUVController, AUVMission):
#
#   auv_fmu_model(<modelIdentifier>
#     TABLE <target>                      the library of its variable table (fmicore::model_info())
#     LIBRARIES <FMI 2.0 target> <FMI 3.0 target>
#     FMI2_SOURCES <files>...  FMI3_SOURCES <files>...   what each library compiles (and sources/ ships)
#     README <file.md>  DOC_SECTIONS <title>...  [FMI3_DOC_SECTIONS <title>...]
#                                         the page's README sections; the FMI 3.0 page adds FMI3_DOC_SECTIONS
#     VARIABLES_MD <file.md>)             the committed Markdown variable table
#
# It makes the build-time tool <identifier in lower case>_model_description (tools/model_description.cpp
# linked with TABLE), both archives <identifier>.fmu and <identifier>-fmi3.fmu (auv_fmu_archive; the
# page links VARIABLES.md to its own variable table), installs them into cosim/ under
# scikit-build-core and, with AUV_BUILD_TESTS, adds the ctests model_descriptions_current_<identifier>
# (both archives carry the XML the table gives now), variables_md_current_<identifier> (the
# committed VARIABLES_MD is current) and handles_<identifier>_fmi2/_fmi3 (tests/handles_harness.cpp:
# freed, foreign and stale handles, four threads, on each library).
#
# binaries/ holds each library for every platform the build makes (auv_fmu_archive's LIBRARY: the
# libraries are declared with auv_fmu_library, so every platform's nested build makes them), and
# documentation/platforms.html says how each was built and is checked.

function(auv_fmu_model model)
  cmake_parse_arguments(PARSE_ARGV 1 A "" "TABLE;README;VARIABLES_MD"
                        "LIBRARIES;FMI2_SOURCES;FMI3_SOURCES;DOC_SECTIONS;FMI3_DOC_SECTIONS")
  string(TOLOWER "${model}" _lower)
  set(_tool ${_lower}_model_description)
  add_executable(${_tool} $<TARGET_OBJECTS:fmu_model_description_tool>)
  target_link_libraries(${_tool} PRIVATE ${A_TABLE} fmi2cs_info fmi3cs_info auv_options)

  list(GET A_LIBRARIES 0 _library2)
  list(GET A_LIBRARIES 1 _library3)
  set(_fmu "${CMAKE_CURRENT_BINARY_DIR}/${model}.fmu")
  set(_fmu3 "${CMAKE_CURRENT_BINARY_DIR}/${model}-fmi3.fmu")
  # targets fmu_<lower>, fmu3_<lower> and build-folder files with -<identifier>; the plant keeps its
  # short ones (fmu, fmu3, modelDescription.xml, ...)
  if(model STREQUAL "AUV6DOF")
    set(_target2 fmu)
    set(_target3 fmu3)
    set(_suffix "")
  else()
    set(_target2 fmu_${_lower})
    set(_target3 fmu3_${_lower})
    set(_suffix "-${model}")
  endif()
  set(_links "VARIABLES.md=#variable-table")
  auv_fmu_archive(${_target2} OUTPUT "${_fmu}" FMI_VERSION 2.0 SUFFIX "${_suffix}" LIBRARY ${_library2}
    SOURCES ${A_FMI2_SOURCES}
    FMI_HEADERS "${FMI2_INCLUDE_DIR}" fmi2Functions.h fmi2FunctionTypes.h fmi2TypesPlatform.h
    README "${A_README}" DOC_SECTIONS ${A_DOC_SECTIONS} DOC_LINKS ${_links})
  auv_fmu_archive(${_target3} OUTPUT "${_fmu3}" FMI_VERSION 3.0 SUFFIX "${_suffix}-fmi3" LIBRARY ${_library3}
    SOURCES ${A_FMI3_SOURCES}
    FMI_HEADERS "${FMI3_INCLUDE_DIR}" fmi3Functions.h fmi3FunctionTypes.h fmi3PlatformTypes.h
    README "${A_README}" DOC_SECTIONS ${A_DOC_SECTIONS} ${A_FMI3_DOC_SECTIONS} DOC_LINKS ${_links})
  if(SKBUILD)
    install(FILES "${_fmu}" "${_fmu3}" DESTINATION cosim)
  endif()

  if(AUV_BUILD_TESTS)
    # the handle contract of the registry (tests/handles_harness.cpp), on both libraries
    if(NOT TARGET handles_harness)
      auv_harness(handles_harness tests/handles_harness.cpp "${FMI2_INCLUDE_DIR}")
      target_include_directories(handles_harness SYSTEM PRIVATE "${FMI3_INCLUDE_DIR}")
    endif()
    add_dependencies(handles_harness ${_target2} ${_target3})
    add_test(NAME handles_${model}_fmi2 COMMAND handles_harness "$<TARGET_FILE:${_library2}>"
                                                "${CMAKE_CURRENT_BINARY_DIR}/modelDescription${_suffix}.xml")
    add_test(NAME handles_${model}_fmi3 COMMAND handles_harness "$<TARGET_FILE:${_library3}>"
                                                "${CMAKE_CURRENT_BINARY_DIR}/modelDescription${_suffix}-fmi3.xml")
    string(REPLACE ";" "|" _sources_arg "${A_FMI2_SOURCES}")
    add_test(NAME model_descriptions_current_${model}
             COMMAND "${CMAKE_COMMAND}" -DTOOL=$<TARGET_FILE:${_tool}>
                     -DFMU2=${_fmu} -DFMU3=${_fmu3} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/md_check_${model}
                     "-DSOURCES=${_sources_arg}"
                     -P "${CMAKE_CURRENT_SOURCE_DIR}/tests/check_model_descriptions.cmake")
    add_test(NAME variables_md_current_${model}
             COMMAND "${CMAKE_COMMAND}" -DTOOL=$<TARGET_FILE:${_tool}>
                     -DCOMMITTED=${A_VARIABLES_MD} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/VARIABLES-${model}.md
                     -P "${CMAKE_CURRENT_SOURCE_DIR}/tests/check_variables_md.cmake")
  endif()
endfunction()
