// sawcal — error and result vocabulary shared by every layer.
//
// The math core never throws: each fallible entry point returns Result<T>, which
// holds either the value or an Error. Error carries a code, a fixed reason text,
// the figure that failed its check against the threshold it was compared with, and
// (where it applies) the index of the offending sample. The I/O layer turns the
// sample index into a JSON path for the user.
#ifndef SAWCAL_RESULT_HPP
#define SAWCAL_RESULT_HPP

#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>

#include <tl/expected.hpp>

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Why a computation refused its input. Every value has a test that produces it.
enum class ErrorCode : std::uint8_t {
  kNotFinite,         ///< a NaN or infinity in the input
  kNotOrthonormal,    ///< rotation block not orthonormal within tolerance
  kReflection,        ///< rotation block has determinant -1
  kBadLastRow,        ///< homogeneous last row is not 0 0 0 1
  kOutOfRange,        ///< a magnitude outside the documented physical range
  kTooFewSamples,     ///< fewer samples than the step's documented minimum
  kStaticMotion,      ///< the samples barely rotate
  kDegenerateAxes,    ///< rotation axes do not span (e.g. all parallel)
  kCoincidentPoints,  ///< two saw points closer than the separation threshold
  kCollinearPoints,   ///< saw points on one line within the threshold
  kInvalidArgument,   ///< an argument outside its documented domain
  kNotConverged,      ///< an iterative solver stopped without converging
  kUnobservable,      ///< the data do not determine an unknown (rank-deficient information)
};

/// A short, stable, lower-case name for an error code (used in reports).
[[nodiscard]] const char* ErrorCodeName(ErrorCode code) noexcept;

/// Marker for "no sample index applies".
constexpr std::size_t kNoIndex = static_cast<std::size_t>(-1);

/// A refusal. `reason` is a fixed text; when `has_figure` is set, `figure` is
/// the value that failed and `threshold` the named limit it was compared
/// against (both 0 and meaningless otherwise: MakeError without a figure).
struct Error {
  ErrorCode code{ErrorCode::kInvalidArgument};
  const char* reason{""};
  double figure{0.0};
  double threshold{0.0};
  std::size_t index{kNoIndex};
  bool has_figure{false};
};

/// Builds an Error without a figure.
[[nodiscard]] Error MakeError(ErrorCode code, const char* reason, std::size_t index = kNoIndex) noexcept;
/// Builds an Error that reports the failing figure and its threshold.
[[nodiscard]] Error MakeError(ErrorCode code, const char* reason, double figure, double threshold,
                              std::size_t index = kNoIndex) noexcept;

/// Human-readable text: "<reason> (found <figure>, limit <threshold>)".
// [impl->req~geometry.error-text~1]
[[nodiscard]] std::string Describe(const Error& error);

template <typename T>
using Result = tl::expected<T, Error>;

using tl::make_unexpected;

/// A non-owning view of a contiguous array (C++17 has no std::span). Bounds are
/// the caller's: the view never allocates and never outlives the data it names.
template <typename T>
class Span {
 public:
  constexpr Span() noexcept = default;
  constexpr Span(T* data, std::size_t size) noexcept : data_(data), size_(size) {}
  // Not formatted: each suppression below must stay on the line it names.
  // clang-format off
  template <typename Container,
            typename = std::enable_if_t<!std::is_same_v<std::remove_cv_t<Container>, Span>>>
  // NOLINTNEXTLINE(google-explicit-constructor) DEV-001: implicit view of a container, like std::span; safe because the view is read-only in every API.
  constexpr Span(Container& c) noexcept : data_(c.data()), size_(c.size()) {}  // cppcheck-suppress noExplicitConstructor ; DEV-001
  /// A read-only view may also name a const or temporary container (as a
  /// function argument, the temporary outlives the call).
  template <typename Container, typename U = T,
            typename = std::enable_if_t<std::is_const_v<U> &&
                                        !std::is_same_v<std::remove_cv_t<Container>, Span>>>
  // NOLINTNEXTLINE(google-explicit-constructor) DEV-001: implicit view of a container, like std::span.
  constexpr Span(const Container& c) noexcept : data_(c.data()), size_(c.size()) {}  // cppcheck-suppress noExplicitConstructor ; DEV-001
  // clang-format on

  [[nodiscard]] constexpr T* data() const noexcept { return data_; }
  [[nodiscard]] constexpr std::size_t size() const noexcept { return size_; }
  [[nodiscard]] constexpr bool empty() const noexcept { return size_ == 0U; }
  [[nodiscard]] constexpr T& operator[](std::size_t i) const noexcept { return data_[i]; }
  [[nodiscard]] constexpr T* begin() const noexcept { return data_; }
  [[nodiscard]] constexpr T* end() const noexcept { return data_ + size_; }

 private:
  T* data_{nullptr};
  std::size_t size_{0U};
};

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_RESULT_HPP
