// Google Benchmark: the simulation experiments' Monte Carlo (per trial, on one
// and on two worker threads: the "defaults under a minute on 2 cores"
// target is 5 experiments × 100 trials) and one whole simulated acquisition.
//
//   ./build/release/bench/sawcal_bench --benchmark_filter='Experiment|Acquire'
//       --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <filesystem>
#include <string>

#include <benchmark/benchmark.h>

#include "sawcal/acquire/acquisition.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/experiment.hpp"
#include "sawcal/sim/sim_world.hpp"

namespace sawcal {
namespace {

constexpr std::size_t kTrials = 8U;

/// All five experiments with kTrials trials each; items = trials, so the
/// reported rate × 100 trials is the time `sawcal simulate --experiment all` needs.
void BM_ExperimentAll(benchmark::State& state) {
  sim::ExperimentOptions options;
  options.trials = kTrials;
  options.threads = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    for (const sim::Experiment e : sim::kAllExperiments) {
      benchmark::DoNotOptimize(sim::RunExperiment(e, options));
    }
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(kTrials));
}
BENCHMARK(BM_ExperimentAll)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

/// One acquisition (30 hand–eye stations, pivot, 3 × 15 tooth stations) against
/// the simulated world, session written after every accepted sample.
void BM_Acquire(benchmark::State& state) {
  const std::string path = (std::filesystem::temp_directory_path() / "sawcal_bench_session.json").string();
  for (auto _ : state) {
    state.PauseTiming();
    std::filesystem::remove(path);
    sim::SimWorldOptions w;
    w.seed = 3U;
    auto world = sim::SimulatedWorld::Create(w);
    acquire::AcquisitionOptions o;
    SessionFile file(path);
    o.tracker_latency = w.tracker_latency;
    const acquire::StationPlan plan = acquire::PlanStations((*world)->Home(), acquire::PlanOptions{});
    state.ResumeTiming();
    benchmark::DoNotOptimize(
        acquire::Acquire((*world)->Arm(), (*world)->Tracker(), (*world)->Person(), file, plan, o, Session{}));
  }
  std::filesystem::remove(path);
}
BENCHMARK(BM_Acquire)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace sawcal
