#include "sawcal/statistics.hpp"

#include <cmath>
#include <limits>

namespace sawcal {
namespace {

constexpr int kMaxTerms = 10000;
constexpr double kRelativeAccuracy = 1e-14;
constexpr double kTiny = 1e-300;

/// P(a, x) by the series e^{−x} x^a / Γ(a+1) · Σ_n x^n / ((a+1)…(a+n)).
double LowerSeries(double a, double x) noexcept {
  double term = 1.0 / a;
  double sum = term;
  for (int n = 1; n < kMaxTerms; ++n) {
    term *= x / (a + static_cast<double>(n));
    sum += term;
    if (std::fabs(term) < std::fabs(sum) * kRelativeAccuracy) {
      break;
    }
  }
  return sum * std::exp(-x + a * std::log(x) - std::lgamma(a));
}

/// Q(a, x) by the continued fraction e^{−x} x^a / Γ(a) · 1/(x+1−a− 1·(1−a)/(x+3−a− …)).
double UpperFraction(double a, double x) noexcept {
  double b = x + 1.0 - a;
  double c = 1.0 / kTiny;
  double d = 1.0 / b;
  double h = d;
  for (int i = 1; i < kMaxTerms; ++i) {
    const double an = -static_cast<double>(i) * (static_cast<double>(i) - a);
    b += 2.0;
    d = an * d + b;
    d = (std::fabs(d) < kTiny) ? kTiny : d;  // Lentz: keep the recurrences off zero
    c = b + an / c;
    c = (std::fabs(c) < kTiny) ? kTiny : c;
    d = 1.0 / d;
    const double step = d * c;
    h *= step;
    if (std::fabs(step - 1.0) < kRelativeAccuracy) {
      break;
    }
  }
  return std::exp(-x + a * std::log(x) - std::lgamma(a)) * h;
}

}  // namespace

double ChiSquareUpperTail(double x, double dof) noexcept {
  // [impl->req~statistics.chi-square~1]
  if (!std::isfinite(x) || !std::isfinite(dof) || (dof <= 0.0)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (x <= 0.0) {
    return 1.0;
  }
  const double a = 0.5 * dof;
  const double half = 0.5 * x;
  if (half < a + 1.0) {
    return 1.0 - LowerSeries(a, half);
  }
  return UpperFraction(a, half);
}

}  // namespace sawcal
