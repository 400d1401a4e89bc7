# One FMU archive of this project (every model's FMI 2.0 and FMI 3.0 archive is made by it, so they
# hold the same kinds of files the same way).
#
#   auv_fmu_archive(<target>
#     OUTPUT <file.fmu>  FMI_VERSION 2.0|3.0  SUFFIX <"" or e.g. -fmi3>
#     SOURCES <files relative to fmu_src/...>         compiled into the binary, shipped in sources/
#     FMI_HEADERS <dir> <header>...                  the FMI headers shipped in sources/
#     BINARIES <platform>|<file>|<target>...         one per binaries/<platform>/ that was built
#     DEPENDS <targets or files>...
#     [MODEL <modelIdentifier>]                      default AUV6DOF
#     [XML_TOOL <target>] [DOC_TOOL <target>]        default auv6dof_model_description, auv6dof_documentation
#     [README <file>]                                default fmu_src/README.md
#     [DOC_SECTIONS <title>...]                      README sections of the page ("fmi3:<title>": FMI 3.0 only);
#                                                    default the plant's
#     [NO_EIGEN])                                    the sources include no Eigen header: none in sources/
# The SUFFIX keeps the build-folder files of different archives apart.
#
# What goes in: modelDescription.xml (auv6dof_model_description; FMI 2.0 with <SourceFiles>),
# binaries/<platform>/ for every entry of BINARIES, sources/ (the SOURCES, the headers beside them,
# the FMI headers, the Eigen headers they include with Eigen's licence, buildDescription.xml),
# documentation/index.html (auv6dof_documentation) and documentation/licenses/license.txt.
# Packed by package_fmu.cmake (fixed order, timestamps and permissions). Files of the build folder
# that the tests read: modelDescription<SUFFIX>.xml, index<SUFFIX>.html, buildDescription<SUFFIX>.xml.
# Uses the caller's _eigen_include, _eigen_files and AUV_MPL2_TEXT (computed once for both FMUs).

function(auv_fmu_archive target)
  cmake_parse_arguments(PARSE_ARGV 1 A "NO_EIGEN" "OUTPUT;FMI_VERSION;SUFFIX;MODEL;XML_TOOL;DOC_TOOL;README"
                        "SOURCES;FMI_HEADERS;BINARIES;DEPENDS;DOC_SECTIONS")
  set(_bin "${CMAKE_CURRENT_BINARY_DIR}")
  set(_src "${CMAKE_CURRENT_SOURCE_DIR}")
  if(NOT A_MODEL)
    set(A_MODEL AUV6DOF)
  endif()
  if(NOT A_XML_TOOL)
    set(A_XML_TOOL auv6dof_model_description)
  endif()
  if(NOT A_DOC_TOOL)
    set(A_DOC_TOOL auv6dof_documentation)
  endif()
  if(NOT A_README)
    set(A_README "${_src}/README.md")
  endif()
  if(NOT A_DOC_SECTIONS)
    set(A_DOC_SECTIONS "Equations" "Default vehicle: NPS AUV II" "Variables" "Capabilities" "Error behaviour"
                       "fmi3:FMI 3.0 twin")
  endif()
  if(A_FMI_VERSION STREQUAL "3.0")
    set(_flag --fmi3)
    set(_xml_sources "")   # FMI 3.0: the source list is in sources/buildDescription.xml only
    set(_major 3)
  else()
    set(_flag "")
    set(_xml_sources ${A_SOURCES})
    set(_major 2)
  endif()
  get_filename_component(_name "${A_OUTPUT}" NAME)

  # sources/: the compiled files, the headers in their folders, the FMI and Eigen headers
  set(_manifest "")
  set(_dirs "")
  set(_inputs "")
  foreach(_f IN LISTS A_SOURCES)
    string(APPEND _manifest "sources/${_f}|${_src}/${_f}\n")
    list(APPEND _inputs "${_src}/${_f}")
    get_filename_component(_dir "${_f}" DIRECTORY)
    list(APPEND _dirs "${_dir}")
  endforeach()
  list(REMOVE_DUPLICATES _dirs)
  foreach(_dir IN LISTS _dirs)
    file(GLOB _headers RELATIVE "${_src}" "${_src}/${_dir}/*.hpp" "${_src}/${_dir}/*.h")
    foreach(_h IN LISTS _headers)
      string(APPEND _manifest "sources/${_h}|${_src}/${_h}\n")
      list(APPEND _inputs "${_src}/${_h}")
    endforeach()
  endforeach()
  list(POP_FRONT A_FMI_HEADERS _fmi_dir)
  foreach(_h IN LISTS A_FMI_HEADERS)
    string(APPEND _manifest "sources/${_h}|${_fmi_dir}/${_h}\n")
  endforeach()
  if(NOT A_NO_EIGEN)
    foreach(_f IN LISTS _eigen_files)
      string(APPEND _manifest "sources/${_f}|${_eigen_include}/${_f}\n")
    endforeach()
    string(APPEND _manifest "sources/Eigen/COPYING.MPL2|${AUV_MPL2_TEXT}\n")
  endif()
  set(_build_description "${_bin}/buildDescription${A_SUFFIX}.xml")
  auv_build_description("${_build_description}" ${A_MODEL} "${A_SOURCES}" "${AUV_FMU_DEFINITIONS}")
  string(APPEND _manifest "sources/buildDescription.xml|${_build_description}\n")

  # documentation/
  set(_licenses "${_bin}/license${A_SUFFIX}.txt")
  if(A_NO_EIGEN)
    set(_eigen_licence "")
    set(_own "")
  else()
    set(_own " outside sources/Eigen/")
    set(_eigen_licence "
sources/Eigen/: headers of Eigen ${Eigen3_VERSION} (https://eigen.tuxfamily.org), copied unmodified.
Eigen is licensed under the Mozilla Public License 2.0; its text is sources/Eigen/COPYING.MPL2.
Files that carry a different notice in their header (BSD) are licensed as that notice says.
")
  endif()
  file(CONFIGURE OUTPUT "${_licenses}" CONTENT
"Licences of the files in this FMU

${A_MODEL} (modelDescription.xml, binaries/, sources/${_own}, documentation/):
MIT licence, auv-cosim contributors.
${_eigen_licence}
sources/fmi${_major}*.h: the FMI ${A_FMI_VERSION} headers of the Modelica Association, 2-Clause BSD licence (see their headers).
" @ONLY)
  string(APPEND _manifest "documentation/licenses/license.txt|${_licenses}\n")
  set(_xml "${_bin}/modelDescription${A_SUFFIX}.xml")
  set(_html "${_bin}/index${A_SUFFIX}.html")
  add_custom_command(
    OUTPUT "${_xml}"
    COMMAND ${A_XML_TOOL} ${_flag} "${_xml}" ${_xml_sources}
    DEPENDS ${A_XML_TOOL}
    COMMENT "Writing modelDescription.xml of ${_name}"
    VERBATIM)
  add_custom_command(
    OUTPUT "${_html}"
    COMMAND ${A_DOC_TOOL} ${_flag} "${A_README}" "${_html}" ${A_DOC_SECTIONS}
    DEPENDS ${A_DOC_TOOL} "${A_README}"
    COMMENT "Writing documentation/index.html of ${_name}"
    VERBATIM)
  string(APPEND _manifest "modelDescription.xml|${_xml}\n")
  string(APPEND _manifest "documentation/index.html|${_html}\n")

  # binaries/
  set(_platforms "")
  foreach(_entry IN LISTS A_BINARIES)
    string(REPLACE "|" ";" _parts "${_entry}")
    list(GET _parts 0 _platform)
    list(GET _parts 1 _file)
    get_filename_component(_leaf "${_file}" NAME)
    if(_file MATCHES "^\\$<TARGET_FILE:([^>]+)>$")
      get_target_property(_leaf ${CMAKE_MATCH_1} OUTPUT_NAME)
      set(_leaf "${_leaf}${CMAKE_SHARED_LIBRARY_SUFFIX}")
    endif()
    string(APPEND _manifest "binaries/${_platform}/${_leaf}|${_file}\n")
    list(APPEND _platforms "${_platform}")
  endforeach()

  set(_manifest_file "${_bin}/fmu_manifest${A_SUFFIX}.txt")
  file(GENERATE OUTPUT "${_manifest_file}" CONTENT "${_manifest}")
  set(_python "")
  if(Python3_Interpreter_FOUND)
    set(_python "-DPYTHON=${Python3_EXECUTABLE}")
  endif()
  string(REPLACE ";" ", " _platform_text "${_platforms}")
  add_custom_command(
    OUTPUT "${A_OUTPUT}"
    COMMAND "${CMAKE_COMMAND}" "-DMANIFEST=${_manifest_file}" "-DSTAGE=${_bin}/fmu_stage${A_SUFFIX}"
            "-DOUTPUT=${A_OUTPUT}" ${_python} -P "${_src}/cmake/package_fmu.cmake"
    DEPENDS ${A_DEPENDS} "${_xml}" "${_html}" ${_inputs} "${_manifest_file}" "${_build_description}"
            "${_src}/cmake/package_fmu.cmake" "${_src}/cmake/zip_fmu.py"
    COMMENT "Packaging ${_name} (${_platform_text}, sources, documentation)"
    VERBATIM)
  add_custom_target(${target} ALL DEPENDS "${A_OUTPUT}")
endfunction()
