// The closed-form solvers allocate nothing on the heap (coding-standard rule 1).
//
// This executable replaces the C allocation functions (malloc, calloc, realloc,
// free) with versions that forward to glibc's own (__libc_malloc …) and count
// the calls made while a test has opened a counting window. Everything that
// allocates ends up there: operator new (libstdc++ calls malloc), Eigen's
// dynamic matrices (aligned_malloc calls malloc), std containers. A window
// around one solver call must count zero. Not built with the sanitizers, which
// interpose the same functions themselves (DEV-005).
#include <atomic>
#include <cstddef>
#include <vector>

#include "sawcal/hand_eye.hpp"
#include "sawcal/pivot.hpp"
#include "sawcal/saw_frame.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/tooth_point.hpp"
#include "support/test_support.hpp"

extern "C" {
void* __libc_malloc(std::size_t size);                     // NOLINT(bugprone-reserved-identifier) DEV-005
void* __libc_calloc(std::size_t count, std::size_t size);  // NOLINT(bugprone-reserved-identifier) DEV-005
void* __libc_realloc(void* p, std::size_t size);           // NOLINT(bugprone-reserved-identifier) DEV-005
void __libc_free(void* p);                                 // NOLINT(bugprone-reserved-identifier) DEV-005
}

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::size_t> g_allocations{0U};
void Count() noexcept {
  if (g_counting.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1U, std::memory_order_relaxed);
  }
}
}  // namespace

// DEV-005: test-only replacements of the C allocator, forwarding to glibc.
extern "C" {
void* malloc(std::size_t size) {  // NOLINT(cert-dcl37-c,cert-dcl51-cpp,bugprone-reserved-identifier) DEV-005
  Count();
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {  // NOLINT(cert-dcl37-c,cert-dcl51-cpp) DEV-005
  Count();
  return __libc_calloc(count, size);
}
void* realloc(void* p, std::size_t size) {  // NOLINT(cert-dcl37-c,cert-dcl51-cpp) DEV-005
  Count();
  return __libc_realloc(p, size);
}
void free(void* p) { __libc_free(p); }  // NOLINT(cert-dcl37-c,cert-dcl51-cpp) DEV-005
}

namespace sawcal {
namespace {

using test::Trace;

/// Counts the heap allocations made while running f.
template <typename F>
std::size_t AllocationsIn(F&& f) {
  g_allocations.store(0U);
  g_counting.store(true);
  f();
  g_counting.store(false);
  return g_allocations.load();
}

// [utest->req~core.no-heap~1]
TEST(NoHeapTest, GivenTheCountingAllocator_WhenAVectorGrows_ThenItCounts) {
  Trace("req~core.no-heap~1");
  // The instrument itself: an allocation in the window must be seen.
  // The vector lives outside the window, so the compiler may not elide its allocation.
  static std::vector<double> sink;
  const std::size_t n = AllocationsIn([&] { sink.assign(100U, 1.0); });
  EXPECT_EQ(sink.size(), 100U);
  EXPECT_GE(n, 1U);
  double trace = 0.0;
  const std::size_t eigen = AllocationsIn([&] { trace = Eigen::MatrixXd::Identity(20, 20).eval().trace(); });
  EXPECT_DOUBLE_EQ(trace, 20.0);
  EXPECT_GE(eigen, 1U);
}

// [utest->req~core.no-heap~1]
TEST(NoHeapTest, GivenSessionData_WhenRunningEachClosedFormSolver_ThenNoHeapAllocation) {
  Trace("req~core.no-heap~1");
  sim::GeneratorOptions o;
  o.seed = 3U;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  const sim::GeneratedSession g = sim::GenerateSession(o);
  const std::vector<HandEyeStation>& stations = *g.session.hand_eye;
  const std::vector<Pose>& pivot = *g.session.pivot;
  std::vector<ToothSample> tooth;
  for (const RecordedToothSample& r : (*g.session.teeth)[0]) {
    ToothSample s;
    s.base_T_flange = r.base_T_flange;
    s.tracker_p_tip = r.tracker_T_probe ? Vec3(*r.tracker_T_probe * g.truth.probe_p_tip) : *r.tracker_p_tip;
    tooth.push_back(s);
  }
  for (const HandEyeSetup setup : {HandEyeSetup::kEyeToHand, HandEyeSetup::kEyeInHand}) {
    for (const HandEyeSolver solver : kAllHandEyeSolvers) {
      bool ok = false;
      EXPECT_EQ(AllocationsIn([&] { ok = SolveHandEye(stations, solver, setup).has_value(); }), 0U)
          << HandEyeSolverName(solver) << " " << HandEyeSetupName(setup);
      EXPECT_TRUE(ok);
    }
  }
  // A refusal allocates nothing either (the reason is a static string).
  const Span<const HandEyeStation> two(stations.data(), 2U);
  bool ok = true;
  EXPECT_EQ(AllocationsIn([&] { ok = SolveHandEye(two, HandEyeSolver::kParkMartin).has_value(); }), 0U);
  EXPECT_FALSE(ok);
  EXPECT_EQ(AllocationsIn([&] { ok = CalibratePivot(pivot).has_value(); }), 0U);
  EXPECT_TRUE(ok);
  for (const ToothMethod m : {ToothMethod::kDirect, ToothMethod::kElimination}) {
    EXPECT_EQ(AllocationsIn([&] { ok = CalibrateToothPoint(tooth, g.truth.base_T_tracker, m).has_value(); }), 0U);
    EXPECT_TRUE(ok);
  }
  EXPECT_EQ(AllocationsIn([&] { ok = SawFrameFromPoints(Vec3(0, 0, 0), Vec3(10, 0, 0), Vec3(5, 4, 0)).has_value(); }),
            0U);
  EXPECT_TRUE(ok);
}

}  // namespace
}  // namespace sawcal
