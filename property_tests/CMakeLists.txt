
add_executable(sawcal_property_tests core_properties_test.cpp)
target_link_libraries(sawcal_property_tests PRIVATE sawcal_test_support rapidcheck GTest::gtest_main
  sawcal_warnings sawcal_instrumentation)
# Two ctest entries of the one binary, each with its own JUnit file: the closed-form
# properties, and the two that run the joint estimate (Ceres, numerical covariance).
# Fixed seed: CI replays the same cases every run (override RC_PARAMS locally to explore).
# Every property runs 200 cases in the GCC and coverage trees (and a developer's Clang
# tree). The sanitizer tree (ASan+UBSan, several times slower) runs the joint-estimate
# properties on the first 25 cases of the same seeded sequence; their 200-case
# evidence comes from the GCC tree.
set(sawcal_joint_properties "EstimatorProperty.*:BladePlaneProperty.*")
if(SAWCAL_SANITIZE)
  set(sawcal_joint_property_cases 25)
else()
  set(sawcal_joint_property_cases 200)
endif()
add_test(NAME sawcal_property_tests
  COMMAND sawcal_property_tests --gtest_filter=-${sawcal_joint_properties}
          --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/sawcal_property_tests.xml)
set_tests_properties(sawcal_property_tests PROPERTIES ENVIRONMENT "RC_PARAMS=seed=20261212 max_success=200")
add_test(NAME sawcal_property_tests_joint
  COMMAND sawcal_property_tests --gtest_filter=${sawcal_joint_properties}
          --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/sawcal_property_tests_joint.xml)
set_tests_properties(sawcal_property_tests_joint PROPERTIES
  ENVIRONMENT "RC_PARAMS=seed=20261212 max_success=${sawcal_joint_property_cases}")
