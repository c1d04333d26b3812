#include "sawcal/sim/plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>

namespace sawcal::plot {
namespace {

// ---------------------------------------------------------------- font ----
// 5 × 7 glyphs, one byte per row (bit 4 = leftmost column), drawn for this file.
struct Glyph {
  char c;
  std::array<std::uint8_t, 7> rows;
};

constexpr std::array<Glyph, 59> kFont = {{
    {' ', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}}, {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}},
    {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}}, {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}},
    {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}}, {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}},
    {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}}, {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}},
    {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}}, {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}},
    {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}}, {'A', {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}}, {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}},
    {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}}, {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}},
    {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}}, {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}},
    {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}}, {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}}, {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}},
    {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}}, {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}},
    {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}}, {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}}, {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}},
    {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}}, {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}},
    {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}}, {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
    {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}}, {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}},
    {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}}, {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}},
    {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}}, {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}},
    {',', {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08}}, {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}},
    {'+', {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00}}, {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}}, {'/', {0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10}},
    {':', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00}}, {'=', {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}}, {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F}},
    {'[', {0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E}}, {']', {0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E}},
    {'|', {0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}}, {'<', {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02}},
    {'>', {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08}}, {'#', {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A}},
    {'*', {0x00, 0x04, 0x15, 0x0E, 0x15, 0x04, 0x00}}, {'\'', {0x04, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00}},
    {'x', {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11}},  // a small multiplication sign
    {';', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x04, 0x08}}, {'?', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04}},
}};

constexpr int kGlyphWidth = 5;
constexpr int kGlyphHeight = 7;
constexpr int kAdvance = 6;

const Glyph& FindGlyph(char c) {
  if ((c >= 'a') && (c <= 'z') && (c != 'x')) {
    c = static_cast<char>(c - 'a' + 'A');
  }
  for (const Glyph& g : kFont) {
    if (g.c == c) {
      return g;
    }
  }
  return kFont.back();  // '?'
}

// ----------------------------------------------------------- checksums ----
std::array<std::uint32_t, 256> MakeCrcTable() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t n = 0U; n < 256U; ++n) {
    std::uint32_t c = n;
    for (int k = 0; k < 8; ++k) {
      c = ((c & 1U) != 0U) ? (0xEDB88320U ^ (c >> 1U)) : (c >> 1U);
    }
    t[n] = c;
  }
  return t;
}

// ---------------------------------------------------------------- PNG -----
class BitWriter {
 public:
  explicit BitWriter(std::string& out) : out_(out) {}
  /// `count` bits of `value`, least significant first (DEFLATE's data order).
  void Bits(std::uint32_t value, int count) {
    for (int i = 0; i < count; ++i) {
      acc_ |= ((value >> static_cast<unsigned>(i)) & 1U) << static_cast<unsigned>(used_);
      ++used_;
      if (used_ == 8) {
        Flush();
      }
    }
  }
  /// A Huffman code: most significant bit first.
  void Code(std::uint32_t code, int length) {
    for (int i = length - 1; i >= 0; --i) {
      Bits((code >> static_cast<unsigned>(i)) & 1U, 1);
    }
  }
  void Finish() {
    if (used_ > 0) {
      Flush();
    }
  }

 private:
  void Flush() {
    out_.push_back(static_cast<char>(acc_));
    acc_ = 0U;
    used_ = 0;
  }
  std::string& out_;
  std::uint32_t acc_{0U};
  int used_{0};
};

void Literal(BitWriter& w, std::uint32_t symbol) {
  if (symbol <= 143U) {
    w.Code(0x30U + symbol, 8);
  } else if (symbol <= 255U) {
    w.Code(0x190U + (symbol - 144U), 9);
  } else if (symbol <= 279U) {
    w.Code(symbol - 256U, 7);
  } else {
    w.Code(0xC0U + (symbol - 280U), 8);
  }
}

/// A match of `length` (3..258) at distance 1 (repeat the previous byte).
void RepeatPrevious(BitWriter& w, std::uint32_t length) {
  static constexpr std::array<std::uint32_t, 29> kBase = {3,  4,  5,  6,  7,  8,  9,  10,  11,  13,
                                                          15, 17, 19, 23, 27, 31, 35, 43,  51,  59,
                                                          67, 83, 99, 115, 131, 163, 195, 227, 258};
  static constexpr std::array<int, 29> kExtra = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                                 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
  std::size_t i = kBase.size() - 1U;
  while (kBase[i] > length) {
    --i;
  }
  Literal(w, 257U + static_cast<std::uint32_t>(i));
  w.Bits(length - kBase[i], kExtra[i]);
  w.Code(0U, 5);  // distance code 0: distance 1, no extra bits
}

std::string Deflate(const std::vector<std::uint8_t>& data) {
  std::string out;
  out.push_back(static_cast<char>(0x78));  // zlib: deflate, 32 KiB window
  out.push_back(static_cast<char>(0x01));  // check bits: 0x7801 % 31 == 0
  BitWriter w(out);
  w.Bits(1U, 1);  // final block
  w.Bits(1U, 2);  // fixed Huffman codes
  std::size_t i = 0U;
  while (i < data.size()) {
    Literal(w, data[i]);
    std::size_t run = 0U;
    while ((i + 1U + run < data.size()) && (data[i + 1U + run] == data[i]) && (run < 258U)) {
      ++run;
    }
    if (run >= 3U) {
      RepeatPrevious(w, static_cast<std::uint32_t>(run));
      i += 1U + run;
    } else {
      ++i;
    }
  }
  Literal(w, 256U);  // end of block
  w.Finish();
  const std::uint32_t adler = Adler32(data.data(), data.size());
  for (int shift = 24; shift >= 0; shift -= 8) {
    out.push_back(static_cast<char>((adler >> static_cast<unsigned>(shift)) & 0xFFU));
  }
  return out;
}

void Be32(std::string& out, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) {
    out.push_back(static_cast<char>((v >> static_cast<unsigned>(shift)) & 0xFFU));
  }
}

void Chunk(std::string& png, const char* type, const std::string& payload) {
  Be32(png, static_cast<std::uint32_t>(payload.size()));
  std::string body(type, 4U);
  body += payload;
  png += body;
  std::vector<std::uint8_t> bytes;
  bytes.reserve(body.size());
  for (const char c : body) {
    bytes.push_back(static_cast<std::uint8_t>(c));
  }
  Be32(png, Crc32(bytes.data(), bytes.size()));
}

// -------------------------------------------------------------- layout ----
constexpr Rgb kBlack{0U, 0U, 0U};
constexpr Rgb kGrey{200U, 200U, 200U};
constexpr Rgb kDark{90U, 90U, 90U};
constexpr Rgb kWhite{255U, 255U, 255U};

std::string Label(double v) {
  std::array<char, 32> buf{};
  (void)std::snprintf(buf.data(), buf.size(), "%g", v);
  return std::string(buf.data());
}

struct Axis {
  double lo{0.0};
  double hi{1.0};
  bool log{false};
  double Map(double v, double p0, double p1) const {
    const double a = log ? std::log10(lo) : lo;
    const double b = log ? std::log10(hi) : hi;
    const double t = ((log ? std::log10(v) : v) - a) / (b - a);
    return p0 + t * (p1 - p0);
  }
};

bool Usable(double v, bool log) { return std::isfinite(v) && (!log || (v > 0.0)); }

Axis ValueAxis(const Panel& panel) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  for (const Series& s : panel.series) {
    for (const std::vector<double>* v : {&s.y, &s.lo, &s.hi}) {
      for (const double y : *v) {
        if (Usable(y, panel.log_y)) {
          lo = std::min(lo, y);
          hi = std::max(hi, y);
        }
      }
    }
  }
  Axis axis;
  axis.log = panel.log_y;
  if (!std::isfinite(lo)) {
    axis.lo = panel.log_y ? 0.1 : 0.0;
    axis.hi = 1.0;
    return axis;
  }
  if (panel.log_y) {
    axis.lo = std::pow(10.0, std::floor(std::log10(lo)));
    axis.hi = std::pow(10.0, std::ceil(std::log10(hi)));
    if (axis.hi <= axis.lo) {
      axis.hi = axis.lo * 10.0;
    }
  } else {
    axis.lo = std::min(0.0, lo);
    axis.hi = (hi > axis.lo) ? hi * 1.1 : axis.lo + 1.0;
  }
  return axis;
}

std::vector<double> ValueTicks(const Axis& axis) {
  std::vector<double> ticks;
  if (axis.log) {
    const double decades = std::log10(axis.hi / axis.lo);
    const auto count = static_cast<int>(std::lround(decades));
    for (int k = 0; k <= count; ++k) {
      const double d = axis.lo * std::pow(10.0, static_cast<double>(k));
      ticks.push_back(d);
      if (decades <= 2.5) {
        for (const double m : {2.0, 5.0}) {
          if (d * m < axis.hi * 0.9999) {
            ticks.push_back(d * m);
          }
        }
      }
    }
  } else {
    const double span = axis.hi - axis.lo;
    const double raw = span / 5.0;
    const double mag = std::pow(10.0, std::floor(std::log10(raw)));
    double step = mag;
    for (const double m : {1.0, 2.0, 5.0, 10.0}) {
      if (mag * m >= raw) {
        step = mag * m;
        break;
      }
    }
    const auto first = static_cast<int>(std::lround(std::ceil(axis.lo / step)));
    const auto last = static_cast<int>(std::lround(std::floor((axis.hi + 1e-9 * span) / step)));
    for (int k = first; k <= last; ++k) {
      ticks.push_back(static_cast<double>(k) * step);
    }
  }
  return ticks;
}

void DrawPanel(Image& img, const Panel& panel, int px, int py, int pw, int ph) {
  const int left = px + 64;
  const int right = px + pw - 12;
  const int top = py + 26;
  const int bottom = py + ph - 40;
  img.Text(px + (pw - Image::TextWidth(panel.title, 1)) / 2, py + 8, panel.title, 1, kBlack);
  const Axis y_axis = ValueAxis(panel);
  // Horizontal grid and value labels.
  for (const double t : ValueTicks(y_axis)) {
    const int y = static_cast<int>(std::lround(y_axis.Map(t, bottom, top)));
    img.Line(left, y, right, y, kGrey, 1, false);
    const std::string s = Label(t);
    img.Text(left - 6 - Image::TextWidth(s, 1), y - 3, s, 1, kBlack);
  }
  img.TextUp(px + 6, (top + bottom) / 2 + Image::TextWidth(panel.y_label, 1) / 2, panel.y_label, 1, kBlack);
  img.Text((left + right - Image::TextWidth(panel.x_label, 1)) / 2, bottom + 24, panel.x_label, 1, kBlack);

  if (!panel.categories.empty()) {
    const double group = static_cast<double>(right - left) / static_cast<double>(panel.categories.size());
    const double n = static_cast<double>(std::max<std::size_t>(1U, panel.series.size()));
    const double bar = group * 0.8 / n;
    for (std::size_t c = 0U; c < panel.categories.size(); ++c) {
      const double g0 = left + group * static_cast<double>(c) + group * 0.1;
      const std::string& name = panel.categories[c];
      img.Text(static_cast<int>(g0 + group * 0.4) - Image::TextWidth(name, 1) / 2, bottom + 8, name, 1, kBlack);
      for (std::size_t s = 0U; s < panel.series.size(); ++s) {
        const Series& ser = panel.series[s];
        if ((c >= ser.y.size()) || !Usable(ser.y[c], y_axis.log)) {
          continue;
        }
        const int x0 = static_cast<int>(g0 + bar * static_cast<double>(s));
        const int x1 = static_cast<int>(g0 + bar * static_cast<double>(s + 1U)) - 2;
        const int y = static_cast<int>(std::lround(y_axis.Map(ser.y[c], bottom, top)));
        img.FillRect(x0, std::max(top, y), x1, bottom, ser.color);
        if ((c < ser.lo.size()) && (c < ser.hi.size())) {
          const double lo = Usable(ser.lo[c], y_axis.log) ? ser.lo[c] : y_axis.lo;
          const double hi = std::min(ser.hi[c], y_axis.hi);
          if (Usable(hi, y_axis.log)) {
            const double xm = 0.5 * (x0 + x1);
            const double ylo = std::min<double>(bottom, y_axis.Map(std::max(lo, y_axis.lo), bottom, top));
            const double yhi = y_axis.Map(hi, bottom, top);
            img.Line(xm, ylo, xm, yhi, kBlack, 1, false);
            img.Line(xm - 3, yhi, xm + 3, yhi, kBlack, 1, false);
          }
        }
      }
    }
  } else {
    double x_lo = std::numeric_limits<double>::infinity();
    double x_hi = -std::numeric_limits<double>::infinity();
    std::vector<double> xs;
    for (const Series& s : panel.series) {
      for (const double x : s.x) {
        x_lo = std::min(x_lo, x);
        x_hi = std::max(x_hi, x);
        if (std::find(xs.begin(), xs.end(), x) == xs.end()) {
          xs.push_back(x);
        }
      }
    }
    if (!std::isfinite(x_lo) || (x_hi <= x_lo)) {
      x_lo = 0.0;
      x_hi = 1.0;
    }
    Axis x_axis;
    x_axis.lo = x_lo;
    x_axis.hi = x_hi;
    const std::size_t label_every = (xs.size() > 6U) ? 2U : 1U;
    for (std::size_t i = 0U; i < xs.size(); ++i) {
      const int x = static_cast<int>(std::lround(x_axis.Map(xs[i], left, right)));
      img.Line(x, bottom, x, bottom + 4, kBlack, 1, false);
      if (i % label_every == 0U) {
        const std::string s = Label(xs[i]);
        img.Text(x - Image::TextWidth(s, 1) / 2, bottom + 8, s, 1, kBlack);
      }
    }
    // Bands first (blended), then the curves over them.
    for (const Series& s : panel.series) {
      if ((s.lo.size() != s.x.size()) || (s.hi.size() != s.x.size())) {
        continue;
      }
      for (std::size_t i = 0U; i + 1U < s.x.size(); ++i) {
        const double xa = x_axis.Map(s.x[i], left, right);
        const double xb = x_axis.Map(s.x[i + 1U], left, right);
        for (int x = static_cast<int>(std::lround(xa)); x < static_cast<int>(std::lround(xb)); ++x) {
          const double t = (x - xa) / (xb - xa);
          const double lo = s.lo[i] + t * (s.lo[i + 1U] - s.lo[i]);
          const double hi = s.hi[i] + t * (s.hi[i + 1U] - s.hi[i]);
          const double clamp_lo = Usable(lo, y_axis.log) ? std::max(lo, y_axis.lo) : y_axis.lo;
          const double clamp_hi = std::min(hi, y_axis.hi);
          if (!Usable(clamp_hi, y_axis.log) || (clamp_hi <= clamp_lo)) {
            continue;
          }
          const int y0 = static_cast<int>(std::lround(y_axis.Map(clamp_hi, bottom, top)));
          const int y1 = static_cast<int>(std::lround(y_axis.Map(clamp_lo, bottom, top)));
          img.FillRect(x, std::max(top, y0), x, std::min(bottom, y1), s.color, 0.15);
        }
      }
    }
    for (const Series& s : panel.series) {
      for (std::size_t i = 0U; i < s.x.size() && i < s.y.size(); ++i) {
        if (!Usable(s.y[i], y_axis.log)) {
          continue;
        }
        const double x = x_axis.Map(s.x[i], left, right);
        const double y = std::clamp(y_axis.Map(s.y[i], bottom, top), static_cast<double>(top),
                                    static_cast<double>(bottom));
        img.FillRect(static_cast<int>(x) - 2, static_cast<int>(y) - 2, static_cast<int>(x) + 2,
                     static_cast<int>(y) + 2, s.color);
        if ((i + 1U < s.y.size()) && Usable(s.y[i + 1U], y_axis.log)) {
          const double x2 = x_axis.Map(s.x[i + 1U], left, right);
          const double y2 = std::clamp(y_axis.Map(s.y[i + 1U], bottom, top), static_cast<double>(top),
                                       static_cast<double>(bottom));
          img.Line(x, y, x2, y2, s.color, 2, s.dashed);
        }
      }
    }
  }
  // Frame last, over everything.
  img.Line(left, top, right, top, kDark, 1, false);
  img.Line(left, bottom, right, bottom, kBlack, 1, false);
  img.Line(left, top, left, bottom, kBlack, 1, false);
  img.Line(right, top, right, bottom, kDark, 1, false);
}

}  // namespace

std::uint32_t Crc32(const std::uint8_t* data, std::size_t size) noexcept {
  static const std::array<std::uint32_t, 256> table = MakeCrcTable();
  std::uint32_t c = 0xFFFFFFFFU;
  for (std::size_t i = 0U; i < size; ++i) {
    c = table[(c ^ data[i]) & 0xFFU] ^ (c >> 8U);
  }
  return c ^ 0xFFFFFFFFU;
}

std::uint32_t Adler32(const std::uint8_t* data, std::size_t size) noexcept {
  std::uint32_t a = 1U;
  std::uint32_t b = 0U;
  for (std::size_t i = 0U; i < size; ++i) {
    a = (a + data[i]) % 65521U;
    b = (b + a) % 65521U;
  }
  return (b << 16U) | a;
}

Image::Image(int width, int height, Rgb background)
    : width_(std::max(1, width)), height_(std::max(1, height)),
      rgb_(static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_) * 3U) {
  for (std::size_t i = 0U; i < rgb_.size(); i += 3U) {
    rgb_[i] = background.r;
    rgb_[i + 1U] = background.g;
    rgb_[i + 2U] = background.b;
  }
}

Rgb Image::At(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(x)) * 3U;
  return Rgb{rgb_.at(i), rgb_.at(i + 1U), rgb_.at(i + 2U)};
}

void Image::Set(int x, int y, Rgb c, double alpha) {
  if ((x < 0) || (y < 0) || (x >= width_) || (y >= height_)) {
    return;
  }
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(x)) * 3U;
  const auto mix = [alpha](std::uint8_t under, std::uint8_t over) {
    return static_cast<std::uint8_t>(std::lround(under + alpha * (static_cast<double>(over) - under)));
  };
  rgb_[i] = mix(rgb_[i], c.r);
  rgb_[i + 1U] = mix(rgb_[i + 1U], c.g);
  rgb_[i + 2U] = mix(rgb_[i + 2U], c.b);
}

void Image::FillRect(int x0, int y0, int x1, int y1, Rgb c, double alpha) {
  for (int y = std::max(0, std::min(y0, y1)); y <= std::min(height_ - 1, std::max(y0, y1)); ++y) {
    for (int x = std::max(0, std::min(x0, x1)); x <= std::min(width_ - 1, std::max(x0, x1)); ++x) {
      Set(x, y, c, alpha);
    }
  }
}

void Image::Line(double x0, double y0, double x1, double y1, Rgb c, int thickness, bool dashed) {
  const double length = std::hypot(x1 - x0, y1 - y0);
  const int steps = std::max(1, static_cast<int>(std::ceil(length * 2.0)));
  const int half = thickness / 2;
  for (int i = 0; i <= steps; ++i) {
    if (dashed && (((i / 12) % 2) == 1)) {  // 6-pixel dashes and gaps
      continue;
    }
    const double t = static_cast<double>(i) / steps;
    const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0)));
    const int y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
    for (int dy = -half; dy < thickness - half; ++dy) {
      for (int dx = -half; dx < thickness - half; ++dx) {
        Set(x + dx, y + dy, c);
      }
    }
  }
}

int Image::TextWidth(const std::string& text, int scale) noexcept {
  return static_cast<int>(text.size()) * kAdvance * scale;
}

void Image::Text(int x, int y, const std::string& text, int scale, Rgb c) {
  for (std::size_t n = 0U; n < text.size(); ++n) {
    const Glyph& g = FindGlyph(text[n]);
    for (int row = 0; row < kGlyphHeight; ++row) {
      for (int col = 0; col < kGlyphWidth; ++col) {
        if (((g.rows[static_cast<std::size_t>(row)] >> static_cast<unsigned>(kGlyphWidth - 1 - col)) & 1U) != 0U) {
          FillRect(x + (static_cast<int>(n) * kAdvance + col) * scale, y + row * scale,
                   x + (static_cast<int>(n) * kAdvance + col) * scale + scale - 1, y + row * scale + scale - 1, c);
        }
      }
    }
  }
}

void Image::TextUp(int x, int y, const std::string& text, int scale, Rgb c) {
  for (std::size_t n = 0U; n < text.size(); ++n) {
    const Glyph& g = FindGlyph(text[n]);
    for (int row = 0; row < kGlyphHeight; ++row) {
      for (int col = 0; col < kGlyphWidth; ++col) {
        if (((g.rows[static_cast<std::size_t>(row)] >> static_cast<unsigned>(kGlyphWidth - 1 - col)) & 1U) != 0U) {
          const int u = static_cast<int>(n) * kAdvance + col;  // along the text
          Set(x + row * scale, y - u * scale, c);
        }
      }
    }
  }
}

std::string EncodePng(const Image& image) {
  const std::size_t stride = static_cast<std::size_t>(image.Width()) * 3U;
  const std::vector<std::uint8_t>& px = image.Pixels();
  std::vector<std::uint8_t> filtered;
  filtered.reserve((stride + 1U) * static_cast<std::size_t>(image.Height()));
  std::vector<std::uint8_t> sub(stride);
  std::vector<std::uint8_t> up(stride);
  for (std::size_t y = 0U; y < static_cast<std::size_t>(image.Height()); ++y) {
    const std::uint8_t* row = px.data() + y * stride;
    const std::uint8_t* prev = (y > 0U) ? row - stride : nullptr;
    std::size_t sub_zeros = 0U;
    std::size_t up_zeros = 0U;
    for (std::size_t i = 0U; i < stride; ++i) {
      sub[i] = static_cast<std::uint8_t>(row[i] - ((i >= 3U) ? row[i - 3U] : 0U));
      up[i] = static_cast<std::uint8_t>(row[i] - ((prev != nullptr) ? prev[i] : 0U));
      sub_zeros += (sub[i] == 0U) ? 1U : 0U;
      up_zeros += (up[i] == 0U) ? 1U : 0U;
    }
    const bool use_up = up_zeros > sub_zeros;
    filtered.push_back(use_up ? 2U : 1U);
    const std::vector<std::uint8_t>& chosen = use_up ? up : sub;
    filtered.insert(filtered.end(), chosen.begin(), chosen.end());
  }
  std::string png("\x89PNG\r\n\x1a\n", 8U);
  std::string ihdr;
  Be32(ihdr, static_cast<std::uint32_t>(image.Width()));
  Be32(ihdr, static_cast<std::uint32_t>(image.Height()));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5U);  // 8 bits, RGB, deflate, adaptive filters, no interlace
  Chunk(png, "IHDR", ihdr);
  Chunk(png, "IDAT", Deflate(filtered));
  Chunk(png, "IEND", std::string());
  return png;
}

Image Render(const Figure& figure) {
  const int columns = std::max(1, figure.columns);
  const int rows = static_cast<int>((figure.panels.size() + static_cast<std::size_t>(columns) - 1U) /
                                    static_cast<std::size_t>(columns));
  const int title_height = 36;
  const int legend_height = 30;
  Image img(columns * figure.panel_width, title_height + std::max(1, rows) * figure.panel_height + legend_height,
            kWhite);
  img.Text((img.Width() - Image::TextWidth(figure.title, 2)) / 2, 10, figure.title, 2, kBlack);
  for (std::size_t i = 0U; i < figure.panels.size(); ++i) {
    const int col = static_cast<int>(i) % columns;
    const int row = static_cast<int>(i) / columns;
    DrawPanel(img, figure.panels[i], col * figure.panel_width, title_height + row * figure.panel_height,
              figure.panel_width, figure.panel_height);
  }
  if (!figure.panels.empty()) {
    int x = 20;
    const int y = img.Height() - legend_height + 10;
    for (const Series& s : figure.panels.front().series) {
      img.Line(x, y + 3, x + 24, y + 3, s.color, 3, s.dashed);
      img.Text(x + 30, y, s.label, 1, kBlack);
      x += 30 + Image::TextWidth(s.label, 1) + 24;
    }
  }
  return img;
}

}  // namespace sawcal::plot
