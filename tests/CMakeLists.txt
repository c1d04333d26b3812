
include(GoogleTest)

# One test binary per layer, each linking only its layer (which brings those below
# it) and the test helpers, so that a library calling into a layer it does not
# link fails to link here (seen: a call from core to ParseSession fails
# sawcal_core_tests with an undefined reference). Fixtures: the simulator
# (sawcal_sim: its random numbers and pose noise, the session generator, the
# simulated world) makes the inputs of the core, refine, pipeline, io and acquire
# tests, and the experiments library (sawcal_experiment) the planted outliers and
# the joint truth of the pipeline tests, and the I/O library (sawcal_io) the
# SessionFile the acquire tests store sessions in and the reader they check it
# with; what such a fixture links (sim: hw, json; experiment: pipeline, refine,
# sim; io: pipeline, json) is not checked in that binary. The hw binary
# links nothing else. Tests that run the command line are in the CLI's binary,
# whatever layer their subject is in.
#
# The test helpers: sawcal_test_base (comparisons, requirement tags, scratch
# folders, a plain loopback listening socket; core only) and sawcal_test_cli
# (in-process CLI runs).
add_library(sawcal_test_base STATIC support/test_support.cpp support/loopback_socket.cpp)
target_include_directories(sawcal_test_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sawcal_test_base PUBLIC sawcal_core GTest::gtest sawcal_warnings sawcal_instrumentation)
add_library(sawcal_test_cli STATIC support/cli_run.cpp)
target_link_libraries(sawcal_test_cli PUBLIC sawcal_test_base sawcal_cli sawcal_warnings sawcal_instrumentation)

# The statistical, allocation and property test binaries link sawcal_test_support:
# every library, through the CLI's.
add_library(sawcal_test_support INTERFACE)
target_link_libraries(sawcal_test_support INTERFACE sawcal_test_cli)

# sawcal_layer_tests(NAME SHARDS LIBS <libraries…> SOURCES <files…>): a test
# binary run as SHARDS ctest entries (GoogleTest sharding: every test case in
# exactly one shard, so that `ctest -j` uses every core); each shard writes its
# own complete JUnit XML file for tools/trace.py.
function(sawcal_layer_tests name shards)
  cmake_parse_arguments(PARSE_ARGV 2 arg "" "" "LIBS;SOURCES")
  add_executable(${name} ${arg_SOURCES})
  # Tests of internal helpers include headers under src/.
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE ${arg_LIBS} sawcal_test_base GTest::gtest_main
    sawcal_warnings sawcal_instrumentation)
  target_compile_definitions(${name} PRIVATE
    SAWCAL_EXTERNAL_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data/external"
    SAWCAL_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples"
    SAWCAL_EXECUTABLE="$<TARGET_FILE:sawcal>" SAWCAL_DEVSIM_EXECUTABLE="$<TARGET_FILE:sawcal-devsim>"
    SAWCAL_DEBIAN_PYTHON="${SAWCAL_DEBIAN_PYTHON}"
    SAWCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SAWCAL_CHROMIUM="${SAWCAL_CHROMIUM}")
  # Some tests run the real executable (redirections an in-process run cannot have).
  add_dependencies(${name} sawcal sawcal-devsim)
  math(EXPR last "${shards} - 1")
  foreach(shard RANGE ${last})
    add_test(NAME ${name}_${shard}
      COMMAND ${name} --gtest_output=xml:${PROJECT_BINARY_DIR}/test-results/${name}_${shard}.xml)
    set_tests_properties(${name}_${shard} PROPERTIES
      ENVIRONMENT "GTEST_TOTAL_SHARDS=${shards};GTEST_SHARD_INDEX=${shard}")
  endforeach()
endfunction()

# tools/sawcal-report is tested through Python and rendered by Debian's Chromium (tools/install-deps.sh).
# Debian's own Python 3 (the one python3-matplotlib and python3-pil install into), not whatever is first on PATH.
find_program(SAWCAL_CHROMIUM chromium REQUIRED)
find_program(SAWCAL_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)

sawcal_layer_tests(sawcal_core_tests 1 LIBS sawcal_core sawcal_sim SOURCES
  core/geometry_test.cpp core/pivot_test.cpp core/hand_eye_test.cpp core/tooth_point_test.cpp
  core/saw_frame_test.cpp external/external_data_test.cpp)
sawcal_layer_tests(sawcal_hw_tests 1 LIBS sawcal_hw SOURCES
  hw/ndi_protocol_test.cpp hw/ndi_tracker_test.cpp hw/operator_test.cpp hw/ndi_session_test.cpp
  hw/transport_test.cpp)
# The OpenIGTLink adapters over loopback against the simulation's server; the
# test packs its own messages with OpenIGTLink.
sawcal_layer_tests(sawcal_igtl_tests 1 LIBS sawcal_igtl sawcal_sim_igtl OpenIGTLink::OpenIGTLink SOURCES
  igtl/igtl_test.cpp)
sawcal_layer_tests(sawcal_refine_tests 1 LIBS sawcal_refine sawcal_sim SOURCES
  refine/hand_eye_refine_test.cpp)
sawcal_layer_tests(sawcal_pipeline_tests 2 LIBS sawcal_pipeline sawcal_sim sawcal_experiment SOURCES
  pipeline/calibration_test.cpp pipeline/stepwise_uncertainty_test.cpp pipeline/acceptance_test.cpp
  pipeline/outlier_test.cpp pipeline/joint_estimate_test.cpp pipeline/blade_plane_test.cpp)
sawcal_layer_tests(sawcal_io_tests 1 LIBS sawcal_io sawcal_sim nlohmann_json::nlohmann_json SOURCES
  io/session_test.cpp io/acceptance_io_test.cpp)
sawcal_layer_tests(sawcal_sim_tests 2 LIBS sawcal_sim sawcal_experiment nlohmann_json::nlohmann_json SOURCES
  sim/session_generator_test.cpp sim/arm_model_test.cpp sim/sim_tracker_test.cpp sim/sim_arm_test.cpp
  sim/experiment_test.cpp sim/fault_script_test.cpp sim/layout_experiment_test.cpp sim/ndi_device_test.cpp
  sim/device_links_test.cpp sim/locked_devices_test.cpp)
sawcal_layer_tests(sawcal_acquire_tests 1 LIBS sawcal_acquire sawcal_sim sawcal_io SOURCES
  acquire/acquisition_test.cpp)
sawcal_layer_tests(sawcal_cli_tests 3 LIBS sawcal_test_cli sawcal_sim sawcal_sim_igtl nlohmann_json::nlohmann_json SOURCES
  cli/cli_test.cpp cli/cli_hardening_test.cpp cli/cli_acceptance_test.cpp cli/report_test.cpp
  cli/plot_experiments_test.cpp cli/result_io_test.cpp cli/acquire_cli_test.cpp cli/blade_plane_cli_test.cpp cli/device_uri_test.cpp cli/acquire_devices_test.cpp
  package/package_test.cpp)

# Statistical claims (coverage of the joint estimate's 95 % regions, the outlier rejection's share found, over
# hundreds of seeded sessions): optimised builds only, and once per CI run (the
# GCC tree; the Clang preset sets SAWCAL_STATISTICAL_TESTS off, since the claims
# are of the numbers, not of the compiler's diagnostics). The coverage and
# sanitizer trees run the small seeded cases of the same code in the unit tests.
option(SAWCAL_STATISTICAL_TESTS "Build and run the Release-only statistical tests (optimised builds)" ON)
if(SAWCAL_STATISTICAL_TESTS AND NOT SAWCAL_COVERAGE AND NOT SAWCAL_SANITIZE AND NOT SAWCAL_FUZZ
   AND CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo)$")
  add_executable(sawcal_statistical_tests statistical/joint_coverage_test.cpp statistical/outlier_rejection_test.cpp
    statistical/blade_plane_target_test.cpp)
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
add_test(NAME example_regenerates
  COMMAND ${CMAKE_COMMAND} -DSAWCAL=$<TARGET_FILE:sawcal> -DEXAMPLES=${PROJECT_SOURCE_DIR}/examples
          -DOUT=${PROJECT_BINARY_DIR}/example-check -P ${PROJECT_SOURCE_DIR}/tests/example_regenerates.cmake)
add_test(NAME example_calibrates
  COMMAND ${CMAKE_COMMAND} -DSAWCAL=$<TARGET_FILE:sawcal> -DPYTHON=${Python3_EXECUTABLE}
          -DSOURCE=${PROJECT_SOURCE_DIR} -DOUT=${PROJECT_BINARY_DIR}/example-check
          -P ${PROJECT_SOURCE_DIR}/tests/example_calibrates.cmake)
# Every experiment from the command line, then drawn by tools/plot_experiments.py; each
# PNG read back by Pillow and each SVG by Python's XML parser.
add_test(NAME simulate_smoke
  COMMAND ${CMAKE_COMMAND} -DSAWCAL=$<TARGET_FILE:sawcal> -DPYTHON=${SAWCAL_DEBIAN_PYTHON}
          -DSOURCE=${PROJECT_SOURCE_DIR} -DOUT=${PROJECT_BINARY_DIR}/simulate-smoke
          -P ${PROJECT_SOURCE_DIR}/tests/simulate_smoke.cmake)
# The traceability tool's own gates (each can fail).
add_test(NAME trace_tool_selftest
  COMMAND ${Python3_EXECUTABLE} -m unittest discover -s ${PROJECT_SOURCE_DIR}/tools/tests -v)
