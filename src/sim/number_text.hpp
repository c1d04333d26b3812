// Internal to the simulation experiments (sawcal_experiment): the one way their
// tables, CSV files and descriptions write a number, with printf's formats.
#ifndef SAWCAL_SRC_SIM_NUMBER_TEXT_HPP
#define SAWCAL_SRC_SIM_NUMBER_TEXT_HPP

#include <string>

namespace sawcal::sim {

/// The `decimals` of NumberText and FiniteText that asks for printf's "%.6g"
/// (six significant digits) instead of a count of digits after the point.
inline constexpr int kSixSignificant = -1;

/// `v` as printf writes it (a NaN or an infinity too: "nan", "-inf"): with
/// `decimals` digits after the point ("%.*f"), or in "%.6g" when decimals is
/// negative (kSixSignificant); right-aligned in `width` characters (0: no padding).
/// At most 47 characters.
[[nodiscard]] std::string NumberText(int decimals, double v, int width = 0);

/// NumberText of a finite `v`; for a NaN or an infinity, `absent` right-aligned
/// in `width` characters ("" in a CSV field, "-" in a table's cell).
[[nodiscard]] std::string FiniteText(int decimals, double v, const char* absent = "", int width = 0);

}  // namespace sawcal::sim

#endif  // SAWCAL_SRC_SIM_NUMBER_TEXT_HPP
