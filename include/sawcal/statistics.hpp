// sawcal — the χ² distribution, for testing a fit against its noise model and
// for the radii of confidence regions. Pure math: no I/O, no heap, throws
// nothing.
#ifndef SAWCAL_STATISTICS_HPP
#define SAWCAL_STATISTICS_HPP

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// χ² quantiles at 0.95 (the 95 % regions the results report).
constexpr double kChiSquare95Dof2 = 5.991464547107979;   ///< 2-D (the blade normal's tilt)
constexpr double kChiSquare95Dof3 = 7.814727903251178;   ///< 3-D (a point)
constexpr double kChiSquare95Dof6 = 12.591587243743977;  ///< 6-D (a pose)

/// Upper tail of the χ² distribution with `dof` degrees of freedom:
/// P(χ²_dof ≥ x) = Q(dof/2, x/2), the regularised upper incomplete gamma
/// function, by its power series for x < a + 1 and by its continued fraction
/// (modified Lentz) otherwise, to a relative accuracy of about 1e-12.
/// Returns 1 for x ≤ 0 and NaN for dof ≤ 0 or a non-finite argument.
// [impl->req~statistics.chi-square~1]
[[nodiscard]] double ChiSquareUpperTail(double x, double dof) noexcept;

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_STATISTICS_HPP
