// sawcal — plots of the simulation experiments as PNG files, with no plotting
// or image library: an RGB raster, lines, spread bands, bars, a built-in 5×7
// pixel font (upper case, digits, a little punctuation; lower case is drawn as
// upper case), and a PNG encoder (filter "Sub" or "Up" per row, one zlib stream
// of fixed-Huffman DEFLATE with run-length matches, CRC-32 per chunk, Adler-32).
#ifndef SAWCAL_SIM_PLOT_HPP
#define SAWCAL_SIM_PLOT_HPP

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace sawcal::plot {

struct Rgb {
  std::uint8_t r{0U};
  std::uint8_t g{0U};
  std::uint8_t b{0U};
};

/// A width × height RGB image, row-major, top row first.
class Image {
 public:
  Image(int width, int height, Rgb background);
  [[nodiscard]] int Width() const noexcept { return width_; }
  [[nodiscard]] int Height() const noexcept { return height_; }
  [[nodiscard]] Rgb At(int x, int y) const;
  /// Pixels outside the image are ignored; alpha in [0, 1] blends over what is there.
  void Set(int x, int y, Rgb c, double alpha = 1.0);
  void FillRect(int x0, int y0, int x1, int y1, Rgb c, double alpha = 1.0);
  void Line(double x0, double y0, double x1, double y1, Rgb c, int thickness, bool dashed);
  /// Text with its top-left corner at (x, y); `scale` pixels per font pixel.
  void Text(int x, int y, const std::string& text, int scale, Rgb c);
  /// Text turned 90° anticlockwise, reading bottom to top, its bottom-left at (x, y).
  void TextUp(int x, int y, const std::string& text, int scale, Rgb c);
  [[nodiscard]] static int TextWidth(const std::string& text, int scale) noexcept;
  [[nodiscard]] const std::vector<std::uint8_t>& Pixels() const noexcept { return rgb_; }

 private:
  int width_;
  int height_;
  std::vector<std::uint8_t> rgb_;
};

/// The PNG file (8-bit RGB) of an image.
// [impl->req~sim.plots~1]
[[nodiscard]] std::string EncodePng(const Image& image);

/// CRC-32 (ISO-HDLC, as PNG uses) and Adler-32 of a byte range.
[[nodiscard]] std::uint32_t Crc32(const std::uint8_t* data, std::size_t size) noexcept;
[[nodiscard]] std::uint32_t Adler32(const std::uint8_t* data, std::size_t size) noexcept;

struct Series {
  std::string label;
  Rgb color{};
  bool dashed{false};
  std::vector<double> x;   ///< line plots: abscissae; bar charts: unused
  std::vector<double> y;   ///< values (one per x, or per category)
  std::vector<double> lo;  ///< lower edge of the spread band / whisker (may be empty)
  std::vector<double> hi;  ///< upper edge
};

struct Panel {
  std::string title;
  std::string x_label;
  std::string y_label;
  bool log_y{true};
  std::vector<std::string> categories;  ///< non-empty: a bar chart, one group per category
  std::vector<Series> series;
};

struct Figure {
  std::string title;
  int columns{2};
  int panel_width{560};
  int panel_height{380};
  std::vector<Panel> panels;
};

/// Draws the panels in a grid under the title, with one legend (the first
/// panel's series) across the bottom. Non-finite or (log axes) non-positive
/// values are left out of the curves.
// [impl->req~sim.plots~1]
[[nodiscard]] Image Render(const Figure& figure);

}  // namespace sawcal::plot

#endif  // SAWCAL_SIM_PLOT_HPP
