#include "number_text.hpp"

#include <array>
#include <cmath>
#include <cstdio>

namespace sawcal::sim {
namespace {

/// Characters of the text buffer: a number and its padding, and the NUL.
constexpr std::size_t kTextBufferChars = 48U;

}  // namespace

std::string NumberText(int decimals, double v, int width) {
  std::array<char, kTextBufferChars> buf{};
  if (decimals < 0) {
    (void)std::snprintf(buf.data(), buf.size(), "%*.6g", width, v);
  } else {
    (void)std::snprintf(buf.data(), buf.size(), "%*.*f", width, decimals, v);
  }
  return std::string(buf.data());
}

std::string FiniteText(int decimals, double v, const char* absent, int width) {
  if (std::isfinite(v)) {
    return NumberText(decimals, v, width);
  }
  std::array<char, kTextBufferChars> buf{};
  (void)std::snprintf(buf.data(), buf.size(), "%*s", width, absent);
  return std::string(buf.data());
}

}  // namespace sawcal::sim
