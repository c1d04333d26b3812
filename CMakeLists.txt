cmake_minimum_required(VERSION 3.25)
project(sawcal VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Saw-blade calibration for surgical robots: pivot, hand-eye, tooth points, saw frame")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# Settings for a build of sawcal itself; under add_subdirectory the including
# project's own choices stand, and the tests and -Werror are off by default.
if(PROJECT_IS_TOP_LEVEL)
  set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
  endif()
endif()

option(BUILD_SHARED_LIBS "Build the product libraries (core, refine, pipeline, io, hw, acquire, igtl) as shared libraries" OFF)
option(SAWCAL_BUILD_TESTS "Build the unit and property tests" ${PROJECT_IS_TOP_LEVEL})
option(SAWCAL_COVERAGE "Instrument for gcov/lcov coverage (GCC)" OFF)
option(SAWCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SAWCAL_WERROR "Treat warnings as errors" ${PROJECT_IS_TOP_LEVEL})
option(SAWCAL_FUZZ "Build the fuzz targets with libFuzzer (Clang); otherwise with a corpus-replay main" OFF)
if(SAWCAL_COVERAGE OR SAWCAL_SANITIZE OR SAWCAL_FUZZ OR NOT PROJECT_IS_TOP_LEVEL)
  set(sawcal_bench_default OFF)
else()
  set(sawcal_bench_default ON)
endif()
option(SAWCAL_BUILD_BENCHMARKS "Build the Google Benchmark programs in bench/ (if the library is found)"
       ${sawcal_bench_default})
if(BUILD_SHARED_LIBS AND SAWCAL_BUILD_TESTS)
  message(FATAL_ERROR "sawcal: the tests call internal helpers that a shared library hides; "
                      "configure a shared build with -DSAWCAL_BUILD_TESTS=OFF (tests/consumer tests it)")
endif()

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
  # Atomic counters: the experiments run their trials on several threads, and
  # increments lost there left counts gcov could not reconcile (CI of 8aac5d2:
  # lcov's "negative counts found"; gone with atomic updates), so a figure could
  # change from run to run.
  # -O1, and Eigen's and Ceres's headers not instrumented: the coverage tree's
  # ctest took 1262 s at -O0 with every header instrumented and takes 32 s so
  # (2 cores; CI of 50ebeb2 hit its 90-minute limit). The report still covers
  # src/ and include/ only; what -O1 changes in the counting is stated in
  # requirements/coding-standard.md, "Coverage counting".
  target_compile_options(sawcal_instrumentation INTERFACE --coverage -fprofile-update=atomic -O1
                         "-fprofile-exclude-files=^/usr/include/(eigen3|ceres)/")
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

# Every library compiles with hidden symbols: a shared build exports only what
# the installed headers declare (their `#pragma GCC visibility push(default)`,
# DEV-007).
function(sawcal_target_defaults name)
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${name} PRIVATE $<BUILD_INTERFACE:sawcal_warnings> $<BUILD_INTERFACE:sawcal_instrumentation>)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
endfunction()

# A product library: static or shared as BUILD_SHARED_LIBS says, installed, and
# known to users as sawcal::<component> (file libsawcal_<component>).
function(sawcal_library component)
  set(name sawcal_${component})
  add_library(${name} ${ARGN})
  add_library(sawcal::${component} ALIAS ${name})
  sawcal_target_defaults(${name})
  set_target_properties(${name} PROPERTIES EXPORT_NAME ${component}
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
endfunction()

# A library of the project's own tools (simulation, experiments, the command
# line): always static, never installed.
function(sawcal_tool_library name)
  add_library(${name} STATIC ${ARGN})
  sawcal_target_defaults(${name})
endfunction()

# Pure math core: no I/O, throws nothing, no heap in the closed-form solvers.
sawcal_library(core
  src/core/result.cpp src/core/geometry.cpp src/core/pivot.cpp src/core/hand_eye.cpp
  src/core/tooth_point.cpp src/core/saw_frame.cpp src/core/statistics.cpp
  src/core/propagation.cpp)
target_link_libraries(sawcal_core PUBLIC Eigen3::Eigen tl::expected)

# The one boundary to Ceres: nonlinear refinement (allocates, may CHECK-abort on
# programmer error; its inputs are validated by the core first).
sawcal_library(refine src/refine/hand_eye_refine.cpp src/refine/joint_estimate.cpp)
target_link_libraries(sawcal_refine PUBLIC sawcal_core PRIVATE Ceres::ceres)

# Pipeline over a Session (no I/O).
sawcal_library(pipeline src/pipeline/calibration.cpp src/pipeline/acceptance.cpp)
target_link_libraries(sawcal_pipeline PUBLIC sawcal_core sawcal_refine)

# The JSON helpers (src/io/json_values.hpp), compiled once into every library
# that reads or writes JSON: io, and the simulation's own files.
add_library(sawcal_json OBJECT src/io/json_values.cpp)
sawcal_target_defaults(sawcal_json)
target_link_libraries(sawcal_json PUBLIC sawcal_core nlohmann_json::nlohmann_json)

# I/O boundary: JSON exceptions stop here.
sawcal_library(io src/io/session_io.cpp src/io/atomic_file.cpp src/io/report_json.cpp
  src/io/acceptance_io.cpp src/io/sha256.cpp src/io/result_io.cpp $<TARGET_OBJECTS:sawcal_json>)
target_link_libraries(sawcal_io PUBLIC sawcal_pipeline PRIVATE nlohmann_json::nlohmann_json)


# Device interfaces and the NDI protocol and transports.
# Bytes over a POSIX descriptor with deadlines (src/hw/fd_io.hpp), compiled once
# into each library with a real byte link: hw's transports and the simulated
# devices' side of them (so a shared hw need not export them).
add_library(sawcal_fd_io OBJECT src/hw/fd_io.cpp)
sawcal_target_defaults(sawcal_fd_io)
target_link_libraries(sawcal_fd_io PUBLIC sawcal_core)
sawcal_library(hw src/hw/ndi_protocol.cpp src/hw/ndi_reply.cpp src/hw/ndi_tracker.cpp src/hw/operator.cpp
  src/hw/ndi_session.cpp src/hw/tcp_transport.cpp src/hw/serial_transport.cpp $<TARGET_OBJECTS:sawcal_fd_io>)
target_link_libraries(sawcal_hw PUBLIC sawcal_core)

# OpenIGTLink devices (a tracker and an arm streaming over OpenIGTLink, e.g. PLUS
# or a robot-side bridge): Debian's libopenigtlink-dev 1.11, linked privately
# (no OpenIGTLink header in sawcal's own headers). Debian installs a legacy
# configuration file that defines variables only; the imported target
# OpenIGTLink::OpenIGTLink is made from them, or from a plain search when it is missing.
find_package(OpenIGTLink QUIET HINTS /usr/lib/openigtlink)
find_path(SAWCAL_OPENIGTLINK_INCLUDE_DIR igtlMessageHeader.h HINTS ${OpenIGTLink_INCLUDE_DIRS}
          PATH_SUFFIXES openigtlink REQUIRED)
find_library(SAWCAL_OPENIGTLINK_LIBRARY NAMES OpenIGTLink HINTS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)
find_package(Threads REQUIRED)
add_library(OpenIGTLink::OpenIGTLink INTERFACE IMPORTED)
set_target_properties(OpenIGTLink::OpenIGTLink PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES ${SAWCAL_OPENIGTLINK_INCLUDE_DIR}
  INTERFACE_LINK_LIBRARIES "${SAWCAL_OPENIGTLINK_LIBRARY};Threads::Threads")
# The byte stream of OpenIGTLink messages over a POSIX socket, compiled once into
# the product library and into the simulation's server (src/igtl/igtl_stream.hpp).
add_library(sawcal_igtl_stream OBJECT src/igtl/igtl_stream.cpp)
sawcal_target_defaults(sawcal_igtl_stream)
target_include_directories(sawcal_igtl_stream PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(sawcal_igtl_stream PUBLIC sawcal_hw)
sawcal_library(igtl src/igtl/igtl_message.cpp src/igtl/igtl_tracker.cpp src/igtl/igtl_arm.cpp
  $<TARGET_OBJECTS:sawcal_igtl_stream>)
target_include_directories(sawcal_igtl PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(sawcal_igtl PUBLIC sawcal_hw PRIVATE OpenIGTLink::OpenIGTLink Threads::Threads)

# Guided acquisition: the state machine and workflow over the hw interfaces and
# the SessionSink interface (session.hpp; io's SessionFile implements it).
sawcal_library(acquire src/acquire/acquisition.cpp)
target_link_libraries(sawcal_acquire PUBLIC sawcal_hw)

# Everything above, as one target.
add_library(sawcal_sawcal INTERFACE)
add_library(sawcal::sawcal ALIAS sawcal_sawcal)
set_target_properties(sawcal_sawcal PROPERTIES EXPORT_NAME sawcal)
target_link_libraries(sawcal_sawcal INTERFACE sawcal_core sawcal_refine sawcal_pipeline sawcal_io sawcal_hw
  sawcal_acquire sawcal_igtl)

# The project's tools, not its product. The simulated world and session
# generator, with its own files (fault scripts):
sawcal_tool_library(sawcal_sim src/sim/session_generator.cpp src/sim/arm_model.cpp src/sim/sim_tracker.cpp
  src/sim/sim_arm.cpp src/sim/sim_world.cpp src/sim/fault_script_io.cpp src/sim/ndi_device.cpp src/sim/device_links.cpp
  src/sim/locked_devices.cpp
  $<TARGET_OBJECTS:sawcal_json> $<TARGET_OBJECTS:sawcal_fd_io>)
target_include_directories(sawcal_sim PRIVATE ${PROJECT_SOURCE_DIR}/src)
# util: openpty (in glibc's libc itself from 2.34; libutil before, an empty stub since).
target_link_libraries(sawcal_sim PUBLIC sawcal_core sawcal_hw PRIVATE nlohmann_json::nlohmann_json util)

# The simulated world served over OpenIGTLink (a tracker's or an arm's stream),
# for the OpenIGTLink adapters' tests and for trying them without a device.
sawcal_tool_library(sawcal_sim_igtl src/sim/igtl_server.cpp src/sim/device_world.cpp
  $<TARGET_OBJECTS:sawcal_igtl_stream>)
target_include_directories(sawcal_sim_igtl PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(sawcal_sim_igtl PUBLIC sawcal_sim sawcal_igtl PRIVATE OpenIGTLink::OpenIGTLink Threads::Threads)

# The paper's simulation experiments (Monte Carlo on worker threads): tables and CSV
# (tools/plot_experiments.py draws the figures).
find_package(Threads REQUIRED)
sawcal_tool_library(sawcal_experiment src/sim/experiment.cpp src/sim/efficiency.cpp src/sim/layout_experiment.cpp
               src/sim/outlier_experiment.cpp src/sim/number_text.cpp)
target_link_libraries(sawcal_experiment PUBLIC sawcal_sim sawcal_refine sawcal_pipeline PRIVATE Threads::Threads)

# Command line (in-process entry point RunCli).
sawcal_tool_library(sawcal_cli src/cli/cli.cpp src/cli/device_uri.cpp src/cli/devices.cpp)
target_include_directories(sawcal_cli PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(sawcal_cli PUBLIC sawcal_io sawcal_sim sawcal_experiment sawcal_acquire sawcal_igtl PRIVATE CLI11::CLI11)

add_executable(sawcal tools/sawcal/main.cpp)
target_link_libraries(sawcal PRIVATE sawcal_cli sawcal_warnings sawcal_instrumentation)
# Simulated devices on loopback, to try `sawcal acquire --tracker URI --arm URI`
# without hardware (a project tool, not installed).
add_executable(sawcal-devsim tools/sawcal-devsim/main.cpp)
target_link_libraries(sawcal-devsim PRIVATE sawcal_sim_igtl CLI11::CLI11 sawcal_warnings sawcal_instrumentation)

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

# Installation: the product libraries, their headers, the CMake package
# (find_package(sawcal [COMPONENTS core refine pipeline io hw acquire igtl])), a
# pkg-config file, the command line and the report tool.
set(SAWCAL_COMPONENTS core refine pipeline io hw acquire igtl)
set(sawcal_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/sawcal)
foreach(component IN LISTS SAWCAL_COMPONENTS)
  install(TARGETS sawcal_${component} EXPORT sawcal-${component}
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT development
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime NAMELINK_COMPONENT development)
  install(EXPORT sawcal-${component} NAMESPACE sawcal:: FILE sawcal-${component}-targets.cmake
          DESTINATION ${sawcal_cmake_dir} COMPONENT development)
endforeach()
install(TARGETS sawcal_sawcal EXPORT sawcal-umbrella)
install(EXPORT sawcal-umbrella NAMESPACE sawcal:: FILE sawcal-umbrella-targets.cmake
        DESTINATION ${sawcal_cmake_dir} COMPONENT development)
install(TARGETS sawcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(PROGRAMS tools/sawcal-report DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(DIRECTORY include/sawcal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT development
        PATTERN sim EXCLUDE PATTERN cli.hpp EXCLUDE)
install(DIRECTORY schemas/ DESTINATION ${CMAKE_INSTALL_DATADIR}/sawcal/schemas COMPONENT development)
install(FILES ${PROJECT_BINARY_DIR}/generated/include/sawcal/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/sawcal COMPONENT development)
configure_package_config_file(cmake/sawcalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/sawcalConfig.cmake
  INSTALL_DESTINATION ${sawcal_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sawcalConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sawcalConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/sawcalConfigVersion.cmake
        DESTINATION ${sawcal_cmake_dir} COMPONENT development)
# pkg-config: one file for all the product libraries. A static build also
# names what they link (Ceres and the libraries it needs at link time).
if(BUILD_SHARED_LIBS)
  # The shared libraries carry what they link (Debian's Ceres is static).
  set(SAWCAL_PC_LIBS_PRIVATE "")
  set(SAWCAL_PC_LIBS "")
else()
  set(SAWCAL_PC_LIBS_PRIVATE "")
  set(SAWCAL_PC_LIBS "-lceres -lglog -lOpenIGTLink -lpthread")
endif()
# The prefix relative to the file, so that an installed tree can be moved.
file(RELATIVE_PATH SAWCAL_PC_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
configure_file(cmake/sawcal.pc.in ${CMAKE_CURRENT_BINARY_DIR}/sawcal.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sawcal.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
        COMPONENT development)

include(cmake/packaging.cmake)
