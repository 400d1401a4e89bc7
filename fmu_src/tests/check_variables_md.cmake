# ctest helper: regenerate VARIABLES.md from the code's table and compare it with the committed one.
execute_process(COMMAND "${TOOL}" --markdown "${OUT}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${TOOL} --markdown failed (${rc})")
endif()
execute_process(COMMAND "${CMAKE_COMMAND}" -E compare_files "${OUT}" "${COMMITTED}" RESULT_VARIABLE diff)
if(NOT diff EQUAL 0)
  message(FATAL_ERROR "${COMMITTED} is out of date: copy ${OUT} over it")
endif()
