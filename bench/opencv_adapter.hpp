// sawcal stations → OpenCV 4.6 calibrateHandEye, eye-to-hand (for the benchmark
// and the comparison only). OpenCV's documented eye-to-hand use: pass the
// base→gripper transforms (flange_T_base) as "gripper2base" and the marker poses
// as "target2cam"; the result is then cam2base = base_T_tracker. Millimetres are
// passed as they are (OpenCV is unit-agnostic).
#ifndef SAWCAL_BENCH_OPENCV_ADAPTER_HPP
#define SAWCAL_BENCH_OPENCV_ADAPTER_HPP

#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "sawcal/hand_eye.hpp"

namespace sawcal::bench {

struct OpenCvInput {
  std::vector<cv::Mat> r_gripper2base, t_gripper2base, r_target2cam, t_target2cam;
};

inline void PutPose(const Pose& p, std::vector<cv::Mat>& r, std::vector<cv::Mat>& t) {
  cv::Mat rm(3, 3, CV_64F);
  cv::Mat tm(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      rm.at<double>(i, j) = p.linear()(i, j);
    }
    tm.at<double>(i, 0) = p.translation()(i);
  }
  r.push_back(rm);
  t.push_back(tm);
}

inline OpenCvInput ToOpenCv(const std::vector<HandEyeStation>& stations) {
  OpenCvInput in;
  for (const HandEyeStation& s : stations) {
    PutPose(s.base_T_flange.inverse(Eigen::Isometry), in.r_gripper2base, in.t_gripper2base);
    PutPose(s.tracker_T_marker, in.r_target2cam, in.t_target2cam);
  }
  return in;
}

inline cv::HandEyeCalibrationMethod OpenCvMethod(HandEyeSolver solver) {
  switch (solver) {
    case HandEyeSolver::kTsaiLenz:
      return cv::CALIB_HAND_EYE_TSAI;
    case HandEyeSolver::kParkMartin:
      return cv::CALIB_HAND_EYE_PARK;
    case HandEyeSolver::kHoraudDornaika:
      return cv::CALIB_HAND_EYE_HORAUD;
    case HandEyeSolver::kAndreff:
      return cv::CALIB_HAND_EYE_ANDREFF;
    default:
      return cv::CALIB_HAND_EYE_DANIILIDIS;
  }
}

/// base_T_tracker by OpenCV's method (Shah has no calibrateHandEye counterpart).
inline Pose OpenCvBaseTTracker(const OpenCvInput& in, HandEyeSolver solver) {
  cv::Mat r;
  cv::Mat t;
  cv::calibrateHandEye(in.r_gripper2base, in.t_gripper2base, in.r_target2cam, in.t_target2cam, r, t,
                       OpenCvMethod(solver));
  Pose p = Pose::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      p.linear()(i, j) = r.at<double>(i, j);
    }
    p.translation()(i) = t.at<double>(i, 0);
  }
  return p;
}

}  // namespace sawcal::bench

#endif  // SAWCAL_BENCH_OPENCV_ADAPTER_HPP
