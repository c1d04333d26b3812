# ctest script: calibrate the bundled example and compare with its truth.
file(MAKE_DIRECTORY ${OUT})
execute_process(COMMAND ${SAWCAL} calibrate ${SOURCE}/examples/session.json -o ${OUT}/result.json RESULT_VARIABLE rc)
# 0: accepted; 5: computed but not accepted (the example's three close teeth
# cannot fix the blade normal within the default 1 degree): both write the result.
if(NOT rc EQUAL 0 AND NOT rc EQUAL 5)
  message(FATAL_ERROR "sawcal calibrate failed on the bundled example: ${rc}")
endif()
file(READ ${OUT}/result.json result)
string(JSON accepted GET "${result}" accepted)
if((rc EQUAL 0 AND NOT accepted) OR (rc EQUAL 5 AND accepted))
  message(FATAL_ERROR "exit ${rc} disagrees with accepted: ${accepted}")
endif()
execute_process(COMMAND ${PYTHON} ${SOURCE}/tools/compare_truth.py ${OUT}/result.json ${SOURCE}/examples/truth.json
                        --max-mm 1.5 RESULT_VARIABLE cmp)
if(NOT cmp EQUAL 0)
  message(FATAL_ERROR "bundled example calibrates outside 1.5 mm of its truth")
endif()
