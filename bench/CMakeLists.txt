# Benchmarks (Google Benchmark): every hand-eye solver and the refinement on 10,
# 50, 200 and 1000 stations; the simulation experiments and a simulated acquisition. With OpenCV's calib3d present (Debian's
# libopencv-dev or libopencv-calib3d-dev; not installed by the project), OpenCV
# 4.6's calibrateHandEye is benchmarked on the same stations, and
# sawcal_opencv_compare prints the accuracy of each method, ours against OpenCV's.
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(STATUS "sawcal: Google Benchmark not found, benchmarks not built")
  return()
endif()

find_path(SAWCAL_OPENCV_INCLUDE opencv2/calib3d.hpp PATHS /usr/include/opencv4)
find_library(SAWCAL_OPENCV_CALIB3D opencv_calib3d)
find_library(SAWCAL_OPENCV_CORE opencv_core)

add_executable(sawcal_bench hand_eye_bench.cpp simulation_bench.cpp)
target_link_libraries(sawcal_bench PRIVATE sawcal_refine sawcal_sim sawcal_experiment sawcal_acquire sawcal_io
  benchmark::benchmark sawcal_warnings)
if(SAWCAL_OPENCV_INCLUDE AND SAWCAL_OPENCV_CALIB3D AND SAWCAL_OPENCV_CORE)
  message(STATUS "sawcal: OpenCV calib3d found, side-by-side benchmark and comparison built")
  target_compile_definitions(sawcal_bench PRIVATE SAWCAL_WITH_OPENCV=1)
  target_include_directories(sawcal_bench SYSTEM PRIVATE ${SAWCAL_OPENCV_INCLUDE})
  target_link_libraries(sawcal_bench PRIVATE ${SAWCAL_OPENCV_CALIB3D} ${SAWCAL_OPENCV_CORE})
  add_executable(sawcal_opencv_compare opencv_compare.cpp)
  target_include_directories(sawcal_opencv_compare SYSTEM PRIVATE ${SAWCAL_OPENCV_INCLUDE})
  target_link_libraries(sawcal_opencv_compare PRIVATE sawcal_refine sawcal_sim sawcal_warnings
    ${SAWCAL_OPENCV_CALIB3D} ${SAWCAL_OPENCV_CORE})
endif()
