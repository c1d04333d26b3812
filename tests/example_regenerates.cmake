# ctest script: regenerate the bundled example and compare it byte for byte.
file(MAKE_DIRECTORY ${OUT})
execute_process(COMMAND ${SAWCAL} simulate-session --seed 2026 --tracker-sigma-mm 0.1 --tracker-sigma-deg 0.1
                        -o ${OUT}/session.json --truth ${OUT}/truth.json RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "simulate-session failed: ${rc}")
endif()
foreach(f session.json truth.json)
  execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT}/${f} ${EXAMPLES}/${f} RESULT_VARIABLE diff)
  if(NOT diff EQUAL 0)
    message(FATAL_ERROR "examples/${f} differs from what the generator writes for its documented command")
  endif()
endforeach()
