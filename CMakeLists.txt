cmake_minimum_required(VERSION 3.25)
project(sawcal VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Saw-blade calibration for surgical robots: pivot, hand-eye, tooth points, saw frame")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(SAWCAL_BUILD_TESTS "Build the unit and property tests" ON)
option(SAWCAL_COVERAGE "Instrument for gcov/lcov coverage (GCC)" OFF)
option(SAWCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SAWCAL_WERROR "Treat warnings as errors" ON)
option(SAWCAL_FUZZ "Build the fuzz targets with libFuzzer (Clang); otherwise with a corpus-replay main" OFF)
if(SAWCAL_COVERAGE OR SAWCAL_SANITIZE OR SAWCAL_FUZZ)
  set(sawcal_bench_default OFF)
else()
  set(sawcal_bench_default ON)
endif()
option(SAWCAL_BUILD_BENCHMARKS "Build the Google Benchmark programs in bench/ (if the library is found)"
       ${sawcal_bench_default})

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Dependencies: Debian 12 packages only (see tools/install-deps.sh).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tl-expected REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Ceres 2.1 REQUIRED)

# Project-wide warning set; applied to our own targets only.
add_library(sawcal_warnings INTERFACE)
target_compile_options(sawcal_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wold-style-cast
  -Wcast-qual -Wnon-virtual-dtor -Woverloaded-virtual -Wdouble-promotion
  -Wimplicit-fallthrough -Wformat=2 -Wundef
  $<$<BOOL:${SAWCAL_WERROR}>:-Werror>)

add_library(sawcal_instrumentation INTERFACE)
if(SAWCAL_COVERAGE)
  target_compile_options(sawcal_instrumentation INTERFACE --coverage -O0 -fno-inline)
  target_link_options(sawcal_instrumentation INTERFACE --coverage)
endif()
if(SAWCAL_FUZZ)
  # Coverage feedback for libFuzzer from every project library, not only the targets.
  target_compile_options(sawcal_instrumentation INTERFACE -fsanitize=fuzzer-no-link)
endif()
if(SAWCAL_SANITIZE)
  target_compile_options(sawcal_instrumentation INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(sawcal_instrumentation INTERFACE -fsanitize=address,undefined)
endif()

# The version, set once above, reaches the code as a generated header.
configure_file(cmake/version.hpp.in ${PROJECT_BINARY_DIR}/generated/include/sawcal/version.hpp @ONLY)

function(sawcal_library name)
  add_library(${name} STATIC ${ARGN})
  add_library(sawcal::${name} ALIAS ${name})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${name} PRIVATE $<BUILD_INTERFACE:sawcal_warnings> $<BUILD_INTERFACE:sawcal_instrumentation>)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# Pure math core: no I/O, throws nothing, no heap in the closed-form solvers.
sawcal_library(sawcal_core
  src/core/result.cpp src/core/geometry.cpp src/core/pivot.cpp src/core/hand_eye.cpp
  src/core/tooth_point.cpp src/core/saw_frame.cpp src/core/statistics.cpp
  src/core/propagation.cpp)
target_link_libraries(sawcal_core PUBLIC Eigen3::Eigen tl::expected)

# The one boundary to Ceres: nonlinear refinement (allocates, may CHECK-abort on
# programmer error; its inputs are validated by the core first).
sawcal_library(sawcal_refine src/refine/hand_eye_refine.cpp src/refine/joint_estimate.cpp)
target_link_libraries(sawcal_refine PUBLIC sawcal_core PRIVATE Ceres::ceres)

# Pipeline over a Session (no I/O).
sawcal_library(sawcal_pipeline src/pipeline/calibration.cpp src/pipeline/acceptance.cpp)
target_link_libraries(sawcal_pipeline PUBLIC sawcal_core sawcal_refine)

# I/O boundary: JSON exceptions stop here.
sawcal_library(sawcal_io src/io/json_values.cpp src/io/session_io.cpp src/io/atomic_file.cpp src/io/report_json.cpp src/io/fault_script_io.cpp
  src/io/acceptance_io.cpp src/io/sha256.cpp src/io/result_io.cpp)
target_link_libraries(sawcal_io PUBLIC sawcal_pipeline sawcal_sim PRIVATE nlohmann_json::nlohmann_json)

# Simulated world and session generator.
sawcal_library(sawcal_sim src/sim/session_generator.cpp src/sim/arm_model.cpp src/sim/sim_tracker.cpp src/sim/sim_arm.cpp
  src/sim/sim_world.cpp)
sawcal_library(sawcal_hw src/hw/ndi_protocol.cpp src/hw/ndi_tracker.cpp)
target_link_libraries(sawcal_hw PUBLIC sawcal_core)
target_link_libraries(sawcal_sim PUBLIC sawcal_core sawcal_hw PRIVATE nlohmann_json::nlohmann_json)

# The paper's simulation experiments (Monte Carlo on worker threads) and their PNG plots.
find_package(Threads REQUIRED)
sawcal_library(sawcal_experiment src/sim/experiment.cpp src/sim/plot.cpp src/sim/efficiency.cpp
               src/sim/outlier_experiment.cpp)
target_link_libraries(sawcal_experiment PUBLIC sawcal_sim sawcal_refine sawcal_pipeline PRIVATE Threads::Threads)

# Guided acquisition: the state machine and workflow over the hw interfaces.
sawcal_library(sawcal_acquire src/acquire/acquisition.cpp)
target_link_libraries(sawcal_acquire PUBLIC sawcal_hw sawcal_io)

# Command line (in-process entry point RunCli).
sawcal_library(sawcal_cli src/cli/cli.cpp)
target_link_libraries(sawcal_cli PUBLIC sawcal_io sawcal_sim sawcal_experiment sawcal_acquire PRIVATE CLI11::CLI11)

add_executable(sawcal tools/sawcal/main.cpp)
target_link_libraries(sawcal PRIVATE sawcal_cli sawcal_warnings sawcal_instrumentation)

if(SAWCAL_BUILD_TESTS)
  enable_testing()
  find_package(GTest 1.12 REQUIRED)
  find_package(rapidcheck REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
  add_subdirectory(property_tests)
  add_subdirectory(fuzz)
endif()
if(SAWCAL_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Installation and the CMake package (find_package(sawcal)).
install(TARGETS sawcal_core sawcal_refine sawcal_pipeline sawcal_io sawcal_sim sawcal_hw sawcal_experiment sawcal_acquire sawcal_cli
        EXPORT sawcalTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS sawcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS tools/sawcal-report DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/sawcal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/generated/include/sawcal/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sawcal)
install(EXPORT sawcalTargets NAMESPACE sawcal:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sawcal)
configure_package_config_file(cmake/sawcalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/sawcalConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sawcal)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sawcalConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sawcalConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/sawcalConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sawcal)
