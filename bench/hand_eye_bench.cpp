// Google Benchmark: each closed-form hand-eye solver, and the Ceres refinement,
// on 10, 50, 200 and 1000 noisy stations (0.1 mm / 0.1° tracker noise, the
// generator's workspace). With SAWCAL_WITH_OPENCV, OpenCV 4.6's calibrateHandEye
// with the same method on the same stations, for the ratio target (each
// closed form under 1/50 of OpenCV's time on 50 stations).
//
//   ./build/release/bench/sawcal_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <map>
#include <vector>

#include <benchmark/benchmark.h>

#include "sawcal/calibration.hpp"
#include "sawcal/hand_eye.hpp"
#include "sawcal/io.hpp"
#include "sawcal/refine.hpp"
#include "sawcal/sim/session_generator.hpp"

#ifdef SAWCAL_WITH_OPENCV
#include "opencv_adapter.hpp"
#endif

namespace sawcal {
namespace {

const std::vector<HandEyeStation>& Stations(std::size_t n) {
  static std::map<std::size_t, std::vector<HandEyeStation>> cache;
  auto it = cache.find(n);
  if (it == cache.end()) {
    sim::GeneratorOptions o;
    o.seed = 42U;
    o.hand_eye_stations = n;
    o.noise.tracker_sigma_mm = 0.1;
    o.noise.tracker_sigma_rad = ToRadians(0.1);
    it = cache.emplace(n, *sim::GenerateSession(o).session.hand_eye).first;
  }
  return it->second;
}

void BM_ClosedForm(benchmark::State& state, HandEyeSolver solver) {
  const std::vector<HandEyeStation>& st = Stations(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    Result<HandEyeResult> r = SolveHandEye(st, solver);
    benchmark::DoNotOptimize(r);
  }
}

void BM_Refine(benchmark::State& state) {
  const std::vector<HandEyeStation>& st = Stations(static_cast<std::size_t>(state.range(0)));
  const HandEyeResult initial = *SolveHandEye(st, HandEyeSolver::kParkMartin);
  for (auto _ : state) {
    Result<HandEyeResult> r = RefineHandEye(st, initial, RefineOptions{}, nullptr);
    benchmark::DoNotOptimize(r);
  }
}

/// A whole `calibrate` (parse, hand-eye with refinement, pivot, both tooth
/// steps, frame) of the largest session the reader accepts: kMaxSectionEntries
/// hand-eye stations, pivot samples and stations per tooth point. The bound on
/// what one accepted session may cost.
void BM_CalibrateAtTheBound(benchmark::State& state, HandEyeSolver solver) {
  sim::GeneratorOptions o;
  o.seed = 7U;
  o.hand_eye_stations = kMaxSectionEntries;
  o.pivot_samples = kMaxSectionEntries;
  o.tooth_stations = kMaxSectionEntries;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  const std::string text = SerializeSession(sim::GenerateSession(o).session);
  CalibrationOptions options;
  options.solver = solver;
  for (auto _ : state) {
    const InputResult<Session> session = ParseSession(text);
    if (!session) {
      state.SkipWithError(session.error().reason.c_str());
      break;
    }
    InputResult<CalibrationReport> r = Calibrate(*session, options);
    benchmark::DoNotOptimize(r);
  }
  state.counters["session_MB"] = static_cast<double>(text.size()) / 1.0e6;
}
BENCHMARK_CAPTURE(BM_CalibrateAtTheBound, park, HandEyeSolver::kParkMartin)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_CalibrateAtTheBound, daniilidis, HandEyeSolver::kDaniilidis)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->UseRealTime();

/// `calibrate` of a session the size of the bundled example (30 hand-eye
/// stations, 60 pivot samples, 15 stations per tooth point; 0.1 mm / 0.1°),
/// parsed once: the stepwise pipeline, and the joint estimate with its
/// covariance (which runs the stepwise pipeline first for its initial value).
void BM_CalibrateExampleSize(benchmark::State& state, Estimator estimator) {
  sim::GeneratorOptions o;
  o.seed = 7U;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  const Session session = sim::GenerateSession(o).session;
  CalibrationOptions options;
  options.estimator = estimator;
  for (auto _ : state) {
    InputResult<CalibrationReport> r = Calibrate(session, options);
    if (!r) {
      state.SkipWithError(r.error().reason.c_str());
      break;
    }
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK_CAPTURE(BM_CalibrateExampleSize, stepwise, Estimator::kStepwise)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_CalibrateExampleSize, joint, Estimator::kJoint)->Unit(benchmark::kMillisecond);

void Sizes(benchmark::internal::Benchmark* b) {
  for (const int n : {10, 50, 200, 1000}) {
    b->Arg(n);
  }
  b->Unit(benchmark::kMicrosecond);
}

BENCHMARK_CAPTURE(BM_ClosedForm, tsai, HandEyeSolver::kTsaiLenz)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_ClosedForm, park, HandEyeSolver::kParkMartin)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_ClosedForm, horaud, HandEyeSolver::kHoraudDornaika)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_ClosedForm, daniilidis, HandEyeSolver::kDaniilidis)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_ClosedForm, andreff, HandEyeSolver::kAndreff)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_ClosedForm, shah, HandEyeSolver::kShah)->Apply(Sizes);
BENCHMARK(BM_Refine)->Apply(Sizes);

#ifdef SAWCAL_WITH_OPENCV
void BM_OpenCv(benchmark::State& state, HandEyeSolver solver) {
  const bench::OpenCvInput in = bench::ToOpenCv(Stations(static_cast<std::size_t>(state.range(0))));
  for (auto _ : state) {
    Pose p = bench::OpenCvBaseTTracker(in, solver);
    benchmark::DoNotOptimize(p);
  }
}
BENCHMARK_CAPTURE(BM_OpenCv, tsai, HandEyeSolver::kTsaiLenz)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_OpenCv, park, HandEyeSolver::kParkMartin)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_OpenCv, horaud, HandEyeSolver::kHoraudDornaika)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_OpenCv, daniilidis, HandEyeSolver::kDaniilidis)->Apply(Sizes);
BENCHMARK_CAPTURE(BM_OpenCv, andreff, HandEyeSolver::kAndreff)->Apply(Sizes);
#endif

}  // namespace
}  // namespace sawcal

BENCHMARK_MAIN();
