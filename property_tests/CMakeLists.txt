
add_executable(sawcal_property_tests core_properties_test.cpp)
target_link_libraries(sawcal_property_tests PRIVATE sawcal_test_support rapidcheck GTest::gtest_main
  sawcal_warnings sawcal_instrumentation)
add_test(NAME sawcal_property_tests
  COMMAND sawcal_property_tests --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/sawcal_property_tests.xml)
# Fixed seed: CI replays the same cases every run (override RC_PARAMS locally to explore).
set_tests_properties(sawcal_property_tests PROPERTIES ENVIRONMENT "RC_PARAMS=seed=20261212 max_success=200")
