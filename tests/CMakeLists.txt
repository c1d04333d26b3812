
include(GoogleTest)

add_library(sawcal_test_support STATIC support/test_support.cpp)
target_include_directories(sawcal_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sawcal_test_support PUBLIC sawcal_cli sawcal_hw GTest::gtest sawcal_warnings sawcal_instrumentation)

add_executable(sawcal_unit_tests
  core/geometry_test.cpp core/pivot_test.cpp core/hand_eye_test.cpp core/tooth_point_test.cpp
  core/saw_frame_test.cpp io/session_test.cpp io/acceptance_io_test.cpp io/result_io_test.cpp pipeline/calibration_test.cpp
  pipeline/stepwise_uncertainty_test.cpp pipeline/acceptance_test.cpp pipeline/outlier_test.cpp
  cli/cli_test.cpp cli/cli_hardening_test.cpp cli/cli_acceptance_test.cpp cli/report_test.cpp
  sim/session_generator_test.cpp sim/arm_model_test.cpp sim/sim_tracker_test.cpp sim/sim_arm_test.cpp
  sim/experiment_test.cpp sim/plot_test.cpp acquire/acquisition_test.cpp sim/fault_script_test.cpp
  external/external_data_test.cpp package/package_test.cpp
  refine/hand_eye_refine_test.cpp refine/joint_estimate_test.cpp hw/ndi_protocol_test.cpp hw/ndi_tracker_test.cpp)
# Tests of internal I/O helpers include src/io/json_values.hpp.
target_include_directories(sawcal_unit_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(sawcal_unit_tests PRIVATE sawcal_test_support GTest::gtest_main
  nlohmann_json::nlohmann_json sawcal_warnings sawcal_instrumentation)
target_compile_definitions(sawcal_unit_tests PRIVATE
  SAWCAL_EXTERNAL_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data/external"
  SAWCAL_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples"
  SAWCAL_EXECUTABLE="$<TARGET_FILE:sawcal>")
# Some tests run the real executable (redirections an in-process run cannot have).
add_dependencies(sawcal_unit_tests sawcal)
# The unit tests run as SAWCAL_TEST_SHARDS ctest entries (GoogleTest sharding:
# every test case in exactly one shard), so that `ctest -j` runs them on every
# core; each shard writes its own complete JUnit XML file for tools/trace.py
# (per-test ctest entries would overwrite one file).
set(SAWCAL_TEST_SHARDS 4 CACHE STRING "ctest entries the unit test executable is split into")
math(EXPR _last_shard "${SAWCAL_TEST_SHARDS} - 1")
foreach(shard RANGE ${_last_shard})
  add_test(NAME sawcal_unit_tests_${shard}
    COMMAND sawcal_unit_tests
            --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/sawcal_unit_tests_${shard}.xml)
  set_tests_properties(sawcal_unit_tests_${shard} PROPERTIES
    ENVIRONMENT "GTEST_TOTAL_SHARDS=${SAWCAL_TEST_SHARDS};GTEST_SHARD_INDEX=${shard}")
endforeach()

# Statistical claims (coverage of the joint estimate's 95 % regions, the outlier rejection's share found, over
# hundreds of seeded sessions): optimised builds only. The coverage and
# sanitizer trees run the small seeded cases of the same code in the unit tests.
if(NOT SAWCAL_COVERAGE AND NOT SAWCAL_SANITIZE AND NOT SAWCAL_FUZZ AND CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo)$")
  add_executable(sawcal_statistical_tests statistical/joint_coverage_test.cpp statistical/outlier_rejection_test.cpp)
  target_link_libraries(sawcal_statistical_tests PRIVATE sawcal_test_support GTest::gtest_main
    sawcal_warnings sawcal_instrumentation)
  add_test(NAME sawcal_statistical_tests
    COMMAND sawcal_statistical_tests
            --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/sawcal_statistical_tests.xml)
endif()

# The closed-form solvers allocate nothing: an executable of its own, because it
# replaces the C allocator to count (DEV-005); the sanitizers interpose the same
# functions, so it is not built with them.
if(NOT SAWCAL_SANITIZE AND NOT SAWCAL_FUZZ)
  add_executable(sawcal_alloc_tests alloc/no_heap_test.cpp)
  target_link_libraries(sawcal_alloc_tests PRIVATE sawcal_test_support GTest::gtest_main
    sawcal_warnings sawcal_instrumentation)
  add_test(NAME sawcal_alloc_tests
    COMMAND sawcal_alloc_tests --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/sawcal_alloc_tests.xml)
endif()

# The bundled example is the generator's output for its documented command line:
# regenerating it must give the same bytes (so it can always be rebuilt and is
# known to come from our own generator), and calibrating it must land within
# 1.5 mm of its truth.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
# tools/sawcal-report is tested through Python and rendered by Debian's Chromium (tools/install-deps.sh).
# Debian's own Python 3 (the one python3-matplotlib and python3-pil install into), not whatever is first on PATH.
find_program(SAWCAL_CHROMIUM chromium REQUIRED)
find_program(SAWCAL_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
target_compile_definitions(sawcal_unit_tests PRIVATE SAWCAL_DEBIAN_PYTHON="${SAWCAL_DEBIAN_PYTHON}"
  SAWCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SAWCAL_CHROMIUM="${SAWCAL_CHROMIUM}")
add_test(NAME example_regenerates
  COMMAND ${CMAKE_COMMAND} -DSAWCAL=$<TARGET_FILE:sawcal> -DEXAMPLES=${PROJECT_SOURCE_DIR}/examples
          -DOUT=${PROJECT_BINARY_DIR}/example-check -P ${PROJECT_SOURCE_DIR}/tests/example_regenerates.cmake)
add_test(NAME example_calibrates
  COMMAND ${CMAKE_COMMAND} -DSAWCAL=$<TARGET_FILE:sawcal> -DPYTHON=${Python3_EXECUTABLE}
          -DSOURCE=${PROJECT_SOURCE_DIR} -DOUT=${PROJECT_BINARY_DIR}/example-check
          -P ${PROJECT_SOURCE_DIR}/tests/example_calibrates.cmake)
# Every experiment from the command line; the plots read back by Python's zlib.
add_test(NAME simulate_smoke
  COMMAND ${CMAKE_COMMAND} -DSAWCAL=$<TARGET_FILE:sawcal> -DPYTHON=${Python3_EXECUTABLE}
          -DSOURCE=${PROJECT_SOURCE_DIR} -DOUT=${PROJECT_BINARY_DIR}/simulate-smoke
          -P ${PROJECT_SOURCE_DIR}/tests/simulate_smoke.cmake)
# The traceability tool's own gates (each can fail).
add_test(NAME trace_tool_selftest
  COMMAND ${Python3_EXECUTABLE} -m unittest discover -s ${PROJECT_SOURCE_DIR}/tools/tests -v)
