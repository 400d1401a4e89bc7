# Packs the FMU archive (script mode, run by the `fmu` target):
#   cmake -DMANIFEST=<file> -DSTAGE=<dir> -DOUTPUT=<x.fmu> [-DPYTHON=<python3>] -P package_fmu.cmake
# MANIFEST has one "<path in the archive>|<file on disk>" per line: modelDescription.xml, every
# binaries/<platform>/ that was built, sources/ and documentation/. The archive is reproducible:
# entries in byte order of their names, one fixed timestamp, fixed permissions (zip_fmu.py). Without
# a Python interpreter it falls back to `cmake -E tar` (same entries and order, but libarchive
# stores the staged files' access/change times, so two builds differ in those bytes).
cmake_minimum_required(VERSION 3.18)
foreach(_var MANIFEST STAGE OUTPUT)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "package_fmu.cmake: -D${_var}=... missing")
  endif()
endforeach()

file(STRINGS "${MANIFEST}" _entries)
file(REMOVE_RECURSE "${STAGE}")
set(_names)
foreach(_entry IN LISTS _entries)
  if(NOT _entry MATCHES "^([^|]+)\\|(.+)$")
    message(FATAL_ERROR "package_fmu.cmake: bad manifest line '${_entry}'")
  endif()
  set(_name "${CMAKE_MATCH_1}")
  set(_file "${CMAKE_MATCH_2}")
  if(NOT EXISTS "${_file}")
    message(FATAL_ERROR "package_fmu.cmake: ${_name}: ${_file} does not exist")
  endif()
  if(_name IN_LIST _names)
    message(FATAL_ERROR "package_fmu.cmake: ${_name} listed twice")
  endif()
  configure_file("${_file}" "${STAGE}/${_name}" COPYONLY)
  list(APPEND _names "${_name}")
endforeach()
list(SORT _names)
string(REPLACE ";" "\n" _list "${_names}")
set(_list_file "${STAGE}.files.txt")
file(WRITE "${_list_file}" "${_list}\n")

if(PYTHON)
  execute_process(COMMAND "${PYTHON}" "${CMAKE_CURRENT_LIST_DIR}/zip_fmu.py" "${OUTPUT}.tmp" "${STAGE}" "${_list_file}"
                  RESULT_VARIABLE _rc)
else()
  execute_process(COMMAND "${CMAKE_COMMAND}" -E tar cf "${OUTPUT}.tmp" --format=zip
                          "--mtime=1980-01-01 00:00:00" "--files-from=${_list_file}"
                  WORKING_DIRECTORY "${STAGE}" RESULT_VARIABLE _rc)
endif()
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "package_fmu.cmake: writing ${OUTPUT} failed (${_rc})")
endif()
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
