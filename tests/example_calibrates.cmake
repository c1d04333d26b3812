# ctest script: calibrate the bundled example and compare with its truth.
file(MAKE_DIRECTORY ${OUT})
execute_process(COMMAND ${SAWCAL} calibrate ${SOURCE}/examples/session.json -o ${OUT}/result.json RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "sawcal calibrate failed on the bundled example: ${rc}")
endif()
execute_process(COMMAND ${PYTHON} ${SOURCE}/tools/compare_truth.py ${OUT}/result.json ${SOURCE}/examples/truth.json
                        --max-mm 1.5 RESULT_VARIABLE cmp)
if(NOT cmp EQUAL 0)
  message(FATAL_ERROR "bundled example calibrates outside 1.5 mm of its truth")
endif()
