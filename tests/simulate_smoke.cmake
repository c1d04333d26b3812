# ctest script: every experiment runs from the command line, and each plot is a
# PNG that Python's zlib (independent of our encoder) reads back.
file(REMOVE_RECURSE ${OUT})
execute_process(COMMAND ${SAWCAL} simulate --experiment all --trials 2 --hand-eye-stations 12 --tooth-stations 8 --out ${OUT}
                RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "sawcal simulate --experiment all failed: ${rc}")
endif()
foreach(name table1 table2 fig6a fig6b fig7 blade efficiency layout)
  if(NOT EXISTS ${OUT}/${name}.csv)
    message(FATAL_ERROR "missing ${name}.csv")
  endif()
  list(APPEND pngs ${OUT}/${name}.png)
endforeach()
execute_process(COMMAND ${PYTHON} ${SOURCE}/tools/check_png.py ${pngs} RESULT_VARIABLE ok)
if(NOT ok EQUAL 0)
  message(FATAL_ERROR "a plot is not a valid PNG")
endif()
