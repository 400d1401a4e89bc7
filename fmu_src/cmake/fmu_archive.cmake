# One FMU archive of this project: every model's FMI 2.0 and FMI 3.0 archive is made by it, with the
# same arguments, so they all hold the same kinds of files the same way.
#
#   auv_fmu_archive(<target>
#     OUTPUT <file.fmu>  FMI_VERSION 2.0|3.0  SUFFIX <"" or e.g. -fmi3>   (the SUFFIX keeps the build-folder
#                                                    files of different archives apart)
#     LIBRARY <target>                               its FMU library (auv_fmu_library): binaries/ gets
#                                                    it for every platform the build makes; its file
#                                                    name is the modelIdentifier, whose table's tool
#                                                    <identifier in lower case>_model_description writes
#                                                    modelDescription.xml
#     SOURCES <files relative to fmu_src/...>         compiled into the binary, shipped in sources/
#     FMI_HEADERS <dir> <header>...                  the FMI headers shipped in sources/
#     [BINARIES <platform>|<file>...]                further binaries/<platform>/ entries
#     README <file.md>  DOC_SECTIONS <title>...      the README and its "## " sections on the page
#     DOC_LINKS <target>=<href>...                   what a README link to a repository file
#                                                    stands for on the page (e.g. VARIABLES.md=#variable-table)
#     DOCUMENTS <path>|<file>|<title>...             more files for documentation/<path>, linked
#                                                    from the page
#     [DEPENDS <targets or files>...])
#
# What goes in: modelDescription.xml (the model's tool; FMI 2.0 with <SourceFiles>),
# binaries/<platform>/ for every entry of BINARIES, sources/ (the SOURCES, the headers beside them,
# the FMI headers, buildDescription.xml, and when one of those files includes <Eigen/...> the
# Eigen headers with Eigen's licence),
# documentation/index.html (tools/documentation.py: markdown-it-py renders the README's top and
# DOC_SECTIONS, the variable table comes from the modelDescription.xml just written),
# documentation/platforms.html (how each binary was built and is checked, cmake/platform_table.cmake),
# documentation/licenses/license.txt and the DOCUMENTS, each linked from the page.
# Every archive is listed in <build>/fmu_archives.txt (what `auv-cosim export-fmu` copies).
# Packed by package_fmu.cmake (fixed order, timestamps and permissions). Files of the build folder
# that the tests read: modelDescription<SUFFIX>.xml, index<SUFFIX>.html, buildDescription<SUFFIX>.xml.
# Uses the caller's _eigen_include, _eigen_files and AUV_MPL2_TEXT (computed once for every FMU).

# The documentation page needs a Python with markdown-it-py (the build requirement of
# pyproject.toml): refuse to configure without one, saying how to get it.
function(auv_require_markdown_renderer)
  if(NOT Python3_Interpreter_FOUND)
    message(FATAL_ERROR "The FMUs' documentation/index.html needs Python 3 with markdown-it-py, and no Python "
                        "interpreter was found: install python3, or pass -DPython3_EXECUTABLE=<python>")
  endif()
  execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import markdown_it"
                  RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "The FMUs' documentation/index.html is rendered by markdown-it-py, which "
                        "${Python3_EXECUTABLE} lacks: ${Python3_EXECUTABLE} -m pip install markdown-it-py "
                        "(or pass -DPython3_EXECUTABLE=<a python that has it>)")
  endif()
endfunction()

function(auv_fmu_archive target)
  cmake_parse_arguments(PARSE_ARGV 1 A "" "OUTPUT;FMI_VERSION;SUFFIX;LIBRARY;README"
                        "SOURCES;FMI_HEADERS;BINARIES;DOC_SECTIONS;DOC_LINKS;DOCUMENTS;DEPENDS")
  auv_require_markdown_renderer()
  set(_bin "${CMAKE_CURRENT_BINARY_DIR}")
  set(_src "${CMAKE_CURRENT_SOURCE_DIR}")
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
  get_target_property(A_MODEL ${A_LIBRARY} OUTPUT_NAME)  # the modelIdentifier
  string(TOLOWER "${A_MODEL}" _tool)
  set(_tool ${_tool}_model_description)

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
  # Eigen's headers (every one <Eigen/Dense> reaches) and licence, if a shipped file includes Eigen
  set(_uses_eigen FALSE)
  foreach(_f IN LISTS _inputs)
    file(STRINGS "${_f}" _eigen_lines REGEX "^[ \t]*#[ \t]*include[ \t]*<Eigen/")
    if(_eigen_lines)
      set(_uses_eigen TRUE)
      break()
    endif()
  endforeach()
  set(_own "")
  set(_eigen_licence "")
  if(_uses_eigen)
    foreach(_f IN LISTS _eigen_files)
      string(APPEND _manifest "sources/${_f}|${_eigen_include}/${_f}\n")
    endforeach()
    string(APPEND _manifest "sources/Eigen/COPYING.MPL2|${AUV_MPL2_TEXT}\n")
    set(_own " outside sources/Eigen/")
    set(_eigen_licence "
sources/Eigen/: headers of Eigen ${Eigen3_VERSION} (https://eigen.tuxfamily.org), copied unmodified.
Eigen is licensed under the Mozilla Public License 2.0; its text is sources/Eigen/COPYING.MPL2.
Files that carry a different notice in their header (BSD) are licensed as that notice says.
")
  endif()
  set(_build_description "${_bin}/buildDescription${A_SUFFIX}.xml")
  auv_build_description("${_build_description}" ${A_MODEL} "${A_SOURCES}" "${AUV_FMU_DEFINITIONS}")
  string(APPEND _manifest "sources/buildDescription.xml|${_build_description}\n")

  # documentation/
  set(_licenses "${_bin}/license${A_SUFFIX}.txt")
  file(CONFIGURE OUTPUT "${_licenses}" CONTENT
"Licences of the files in this FMU

${A_MODEL} (modelDescription.xml, binaries/, sources/${_own}, documentation/):
MIT licence, auv-cosim contributors.
${_eigen_licence}
sources/fmi${_major}*.h: the FMI ${A_FMI_VERSION} headers of the Modelica Association, 2-Clause BSD licence (see their headers).
" @ONLY)
  # the library for every platform of the build (binaries/, below), and documentation/platforms.html
  set(_rows "${_bin}/platforms${A_SUFFIX}.rows")
  set(_platforms_html "${_bin}/platforms${A_SUFFIX}.html")
  auv_fmu_binaries(${A_LIBRARY} ${A_FMI_VERSION} _library_binaries _library_depends "${_rows}")
  list(PREPEND A_BINARIES ${_library_binaries})
  list(APPEND A_DEPENDS ${_library_depends})
  add_custom_command(
    OUTPUT "${_platforms_html}"
    COMMAND "${CMAKE_COMMAND}" "-DROWS=${_rows}" "-DOUTPUT=${_platforms_html}" "-DFMU=${_name}"
            "-DFMI_VERSION=${A_FMI_VERSION}" "-DFLAGS=${AUV_FMU_FLAGS_TEXT}"
            -P "${_src}/cmake/platform_table.cmake"
    DEPENDS ${_library_depends} "${_rows}" "${_src}/cmake/platform_table.cmake" "${_src}/cmake/platforms.cmake"
    COMMENT "Writing documentation/platforms.html of ${_name}"
    VERBATIM)
  set(_documents "platforms.html|${_platforms_html}|Platforms: how each binary was built and checked"
                 "licenses/license.txt|${_licenses}|Licences of the files in this FMU" ${A_DOCUMENTS})
  set(_doc_args "")
  set(_doc_files "")
  foreach(_entry IN LISTS _documents)
    string(REPLACE "|" ";" _parts "${_entry}")
    list(GET _parts 0 _path)
    list(GET _parts 1 _file)
    list(GET _parts 2 _title)
    string(APPEND _manifest "documentation/${_path}|${_file}\n")
    list(APPEND _doc_args --document "${_path}=${_title}")
    list(APPEND _doc_files "${_file}")
  endforeach()
  foreach(_section IN LISTS A_DOC_SECTIONS)
    list(APPEND _doc_args --section "${_section}")
  endforeach()
  foreach(_link IN LISTS A_DOC_LINKS)
    list(APPEND _doc_args --link "${_link}")
  endforeach()
  set(_xml "${_bin}/modelDescription${A_SUFFIX}.xml")
  set(_html "${_bin}/index${A_SUFFIX}.html")
  add_custom_command(
    OUTPUT "${_xml}"
    COMMAND ${_tool} ${_flag} "${_xml}" ${_xml_sources}
    DEPENDS ${_tool}
    COMMENT "Writing modelDescription.xml of ${_name}"
    VERBATIM)
  add_custom_command(
    OUTPUT "${_html}"
    COMMAND "${Python3_EXECUTABLE}" "${_src}/tools/documentation.py" "${_xml}" "${A_README}" "${_html}" ${_doc_args}
    DEPENDS "${_xml}" "${A_README}" "${_src}/tools/documentation.py"
    COMMENT "Writing documentation/index.html of ${_name}"
    VERBATIM)
  string(APPEND _manifest "modelDescription.xml|${_xml}\n")
  string(APPEND _manifest "documentation/index.html|${_html}\n")

  # binaries/: the library for every platform of the build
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
    DEPENDS ${A_DEPENDS} "${_xml}" "${_html}" ${_inputs} ${_doc_files} "${_manifest_file}" "${_build_description}"
            "${_src}/cmake/package_fmu.cmake" "${_src}/cmake/zip_fmu.py"
    COMMENT "Packaging ${_name} (${_platform_text}, sources, documentation)"
    VERBATIM)
  add_custom_target(${target} ALL DEPENDS "${A_OUTPUT}")
  set_property(GLOBAL APPEND PROPERTY AUV_FMU_ARCHIVES "${A_OUTPUT}")
  get_property(_archives GLOBAL PROPERTY AUV_FMU_ARCHIVES)
  string(REPLACE ";" "\n" _archives "${_archives}")
  file(WRITE "${CMAKE_BINARY_DIR}/fmu_archives.txt" "${_archives}\n")
endfunction()
