// Accuracy of each closed-form method, sawcal's against OpenCV 4.6's
// calibrateHandEye, on the same simulated stations: RMS over seeds of the
// base_T_tracker translation (mm) and rotation (deg) error against the truth.
//
//   ./build/release/bench/sawcal_opencv_compare [seeds=20] [stations=30] [sigma_mm=0.1] [sigma_deg=0.1]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "opencv_adapter.hpp"
#include "sawcal/refine.hpp"
#include "sawcal/sim/session_generator.hpp"

int main(int argc, char** argv) {
  using namespace sawcal;  // NOLINT(google-build-using-namespace) a tool's main
  const int seeds = (argc > 1) ? std::atoi(argv[1]) : 20;
  const std::size_t stations = (argc > 2) ? static_cast<std::size_t>(std::atoi(argv[2])) : 30U;
  const double sigma_mm = (argc > 3) ? std::atof(argv[3]) : 0.1;
  const double sigma_deg = (argc > 4) ? std::atof(argv[4]) : 0.1;
  struct Acc {
    double ours_mm = 0.0, ours_deg = 0.0, cv_mm = 0.0, cv_deg = 0.0;
    int ours_wins = 0;
  };
  Acc acc[6];
  double refined_mm = 0.0;
  double refined_deg = 0.0;
  for (int s = 0; s < seeds; ++s) {
    sim::GeneratorOptions o;
    o.seed = 1000U + static_cast<std::uint64_t>(s);
    o.hand_eye_stations = stations;
    o.noise.tracker_sigma_mm = sigma_mm;
    o.noise.tracker_sigma_rad = ToRadians(sigma_deg);
    const sim::GeneratedSession g = sim::GenerateSession(o);
    const std::vector<HandEyeStation>& st = *g.session.hand_eye;
    const bench::OpenCvInput in = bench::ToOpenCv(st);
    const Pose& truth = g.truth.base_T_tracker;
    const auto err = [&](const Pose& p, double& mm, double& deg) {
      const double e_mm = (p.translation() - truth.translation()).norm();
      const double e_deg = ToDegrees(RotationAngle(p.linear().transpose() * truth.linear()));
      mm += e_mm * e_mm;
      deg += e_deg * e_deg;
      return e_mm;
    };
    int k = 0;
    for (const HandEyeSolver solver : kAllHandEyeSolvers) {
      const Result<HandEyeResult> ours = SolveHandEye(st, solver);
      if (!ours) {
        std::fprintf(stderr, "refused: %s\n", Describe(ours.error()).c_str());
        return 1;
      }
      const double a = err(ours->base_T_fixed, acc[k].ours_mm, acc[k].ours_deg);
      if (solver != HandEyeSolver::kShah) {
        const double b = err(bench::OpenCvBaseTTracker(in, solver), acc[k].cv_mm, acc[k].cv_deg);
        acc[k].ours_wins += (a <= b) ? 1 : 0;
      }
      if (solver == HandEyeSolver::kParkMartin) {
        const Result<HandEyeResult> refined = RefineHandEye(st, *ours, RefineOptions{}, nullptr);
        err(refined->base_T_fixed, refined_mm, refined_deg);
      }
      ++k;
    }
  }
  std::printf("%d seeds, %zu stations, tracker noise %.3g mm / %.3g deg per axis\n", seeds, stations, sigma_mm,
              sigma_deg);
  std::printf("%-11s %14s %14s %14s %14s %10s\n", "method", "sawcal mm", "OpenCV mm", "sawcal deg", "OpenCV deg",
              "sawcal<=cv");
  int k = 0;
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    const double n = static_cast<double>(seeds);
    if (solver == HandEyeSolver::kShah) {
      std::printf("%-11s %14.3f %14s %14.4f %14s %10s\n", HandEyeSolverName(solver), std::sqrt(acc[k].ours_mm / n), "-",
                  std::sqrt(acc[k].ours_deg / n), "-", "-");
    } else {
      std::printf("%-11s %14.3f %14.3f %14.4f %14.4f %7d/%d\n", HandEyeSolverName(solver),
                  std::sqrt(acc[k].ours_mm / n), std::sqrt(acc[k].cv_mm / n), std::sqrt(acc[k].ours_deg / n),
                  std::sqrt(acc[k].cv_deg / n), acc[k].ours_wins, seeds);
    }
    ++k;
  }
  std::printf("%-11s %14.3f %14s %14.4f\n", "refined", std::sqrt(refined_mm / seeds), "",
              std::sqrt(refined_deg / seeds));
  return 0;
}
