# documentation/platforms.html of an FMU archive (script mode, run when the binaries are built):
#   cmake -DROWS=<file> -DOUTPUT=<platforms.html> -DFMU=<file name> -DFMI_VERSION=<2.0|3.0>
#         "-DFLAGS=<compile flags>" -P platform_table.cmake
# ROWS has one line per binaries/ folder (written by auv_fmu_binaries, cmake/fmu_binaries.cmake):
# "<folder>|<file>|<built from>|<how>|<minimum>|<check>". The page gives per folder the file, its
# size and SHA-256, how it was built and for which minimum system, and how the project checks it.
cmake_minimum_required(VERSION 3.18)
foreach(_var ROWS OUTPUT FMU FMI_VERSION FLAGS)
  if(NOT DEFINED ${_var})
    message(FATAL_ERROR "platform_table.cmake: -D${_var}=... missing")
  endif()
endforeach()

function(_escape text out)
  string(REPLACE "&" "&amp;" text "${text}")
  string(REPLACE "<" "&lt;" text "${text}")
  string(REPLACE ">" "&gt;" text "${text}")
  set(${out} "${text}" PARENT_SCOPE)
endfunction()

file(STRINGS "${ROWS}" _rows)
set(_body "")
set(_darwin FALSE)
foreach(_row IN LISTS _rows)
  string(REPLACE "|" ";" _cols "${_row}")
  list(LENGTH _cols _n)
  if(NOT _n EQUAL 6)
    message(FATAL_ERROR "platform_table.cmake: bad row '${_row}'")
  endif()
  list(GET _cols 0 _folder)
  list(GET _cols 1 _file)
  list(GET _cols 2 _from)
  list(GET _cols 3 _how)
  list(GET _cols 4 _minimum)
  list(GET _cols 5 _check)
  if(NOT EXISTS "${_file}")
    message(FATAL_ERROR "platform_table.cmake: ${_folder}: ${_file} does not exist")
  endif()
  if(_folder MATCHES "darwin")
    set(_darwin TRUE)
  endif()
  get_filename_component(_leaf "${_file}" NAME)
  file(SIZE "${_file}" _size)
  file(SHA256 "${_file}" _sha)
  foreach(_v _from _how _minimum _check)
    _escape("${${_v}}" ${_v})
  endforeach()
  string(APPEND _body "<tr><td><code>binaries/${_folder}/${_leaf}</code></td><td>${_from}</td><td>${_how}</td>"
                      "<td>${_minimum}</td><td>${_check}</td><td>${_size}</td><td><code>${_sha}</code></td></tr>\n")
endforeach()

set(_note "")
if(_darwin)
  string(CONCAT _note "<p><strong>The macOS binaries are cross-compiled and checked statically, not run:</strong> "
                "the project has no macOS machine. They are checked for their Mach-O architectures, their "
                "exported symbols, the libraries they link and their minimum macOS version.</p>\n")
endif()
file(WRITE "${OUTPUT}.tmp"
"<!DOCTYPE html>
<html lang=\"en\">
<head>
<meta charset=\"utf-8\">
<title>${FMU}: platforms</title>
<style>body{font-family:sans-serif;max-width:80em;margin:2em auto;padding:0 1em}table{border-collapse:collapse}td,th{border:1px solid #999;padding:.3em .5em;vertical-align:top;text-align:left}code{font-size:90%}</style>
</head>
<body>
<h1>${FMU}: the binaries and how each was built and checked</h1>
<p>FMI ${FMI_VERSION} Co-Simulation. Every binary is built from the files in <code>sources/</code>
(<code>${FLAGS}</code>, the C++ runtime linked in, exactly the FMI functions exported) by the project's CMake build (<code>fmu_src/</code>; the platform table
is <code>fmu_src/cmake/platforms.cmake</code>). The checks below are those of the project's test
suite (<code>tests/fmu/</code>), run in CI on the archives <code>auv-cosim export-fmu --all-platforms</code>
writes. Any other platform: compile <code>sources/</code> (see index.html).</p>
${_note}<table>
<thead><tr><th>binary</th><th>platform</th><th>built by</th><th>minimum system</th><th>how it is checked</th><th>bytes</th><th>SHA-256</th></tr></thead>
<tbody>
${_body}</tbody>
</table>
</body>
</html>
")
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
