// Tests of the PNG plots: checksums against published check values, the raster
// primitives, and the encoder read back through a DEFLATE decoder written here
// from RFC 1951 (stored and fixed-Huffman blocks) with the PNG filters undone.
#include "sawcal/sim/plot.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/test_support.hpp"

namespace sawcal::plot {
namespace {

using test::Trace;

std::uint32_t Be32(const std::string& s, std::size_t at) {
  return (static_cast<std::uint32_t>(static_cast<unsigned char>(s.at(at))) << 24U) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(s.at(at + 1U))) << 16U) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(s.at(at + 2U))) << 8U) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(s.at(at + 3U)));
}

class BitReader {
 public:
  BitReader(const std::string& s, std::size_t start) : s_(s), byte_(start) {}
  std::uint32_t Bits(int n) {
    std::uint32_t v = 0U;
    for (int i = 0; i < n; ++i) {
      const auto b = static_cast<unsigned char>(s_.at(byte_));
      v |= ((static_cast<std::uint32_t>(b) >> static_cast<unsigned>(bit_)) & 1U) << static_cast<unsigned>(i);
      if (++bit_ == 8) {
        bit_ = 0;
        ++byte_;
      }
    }
    return v;
  }
  /// Reads a Huffman code MSB first, one bit at a time.
  std::uint32_t CodeBit(std::uint32_t so_far) { return (so_far << 1U) | Bits(1); }
  void Seek(std::size_t byte) {
    byte_ = byte;
    bit_ = 0;
  }
  void Align() {
    if (bit_ != 0) {
      bit_ = 0;
      ++byte_;
    }
  }
  std::size_t Byte() const { return byte_; }

 private:
  const std::string& s_;
  std::size_t byte_;
  int bit_{0};
};

/// Fixed literal/length symbol (RFC 1951 §3.2.6).
std::uint32_t FixedSymbol(BitReader& r) {
  std::uint32_t code = 0U;
  for (int len = 1; len <= 9; ++len) {
    code = r.CodeBit(code);
    if ((len == 7) && (code <= 0x17U)) {
      return 256U + code;
    }
    if (len == 8) {
      if ((code >= 0x30U) && (code <= 0xBFU)) {
        return code - 0x30U;
      }
      if ((code >= 0xC0U) && (code <= 0xC7U)) {
        return 280U + (code - 0xC0U);
      }
    }
    if ((len == 9) && (code >= 0x190U) && (code <= 0x1FFU)) {
      return 144U + (code - 0x190U);
    }
  }
  throw std::runtime_error("bad fixed code");
}

std::vector<std::uint8_t> Inflate(const std::string& z) {
  static constexpr std::array<std::uint32_t, 29> kLenBase = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,
                                                             15, 17, 19, 23, 27, 31, 35, 43, 51,  59,
                                                             67, 83, 99, 115, 131, 163, 195, 227, 258};
  static constexpr std::array<int, 29> kLenExtra = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                                    2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
  static constexpr std::array<std::uint32_t, 30> kDistBase = {
      1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073,
      4097, 6145, 8193, 12289, 16385, 24577};
  if ((((static_cast<unsigned>(static_cast<unsigned char>(z.at(0))) << 8U) |
        static_cast<unsigned char>(z.at(1))) % 31U) != 0U) {
    throw std::runtime_error("bad zlib header check");
  }
  std::vector<std::uint8_t> out;
  BitReader r(z, 2U);
  bool last = false;
  while (!last) {
    last = r.Bits(1) == 1U;
    const std::uint32_t type = r.Bits(2);
    if (type == 0U) {
      r.Align();
      const std::size_t at = r.Byte();
      const std::size_t len = static_cast<std::size_t>(static_cast<unsigned char>(z.at(at))) |
                              (static_cast<std::size_t>(static_cast<unsigned char>(z.at(at + 1U))) << 8U);
      BitReader skip(z, at + 4U);
      for (std::size_t i = 0U; i < len; ++i) {
        out.push_back(static_cast<std::uint8_t>(skip.Bits(8)));
      }
      r.Seek(at + 4U + len);
      continue;
    }
    if (type != 1U) {
      throw std::runtime_error("dynamic Huffman blocks are not expected from this encoder");
    }
    for (;;) {
      const std::uint32_t sym = FixedSymbol(r);
      if (sym < 256U) {
        out.push_back(static_cast<std::uint8_t>(sym));
      } else if (sym == 256U) {
        break;
      } else {
        const std::size_t li = sym - 257U;
        const std::uint32_t length = kLenBase.at(li) + r.Bits(kLenExtra.at(li));
        std::uint32_t dcode = 0U;
        for (int i = 0; i < 5; ++i) {
          dcode = r.CodeBit(dcode);
        }
        const int dextra = (dcode < 4U) ? 0 : static_cast<int>(dcode / 2U) - 1;
        const std::uint32_t distance = kDistBase.at(dcode) + r.Bits(dextra);
        if (distance > out.size()) {
          throw std::runtime_error("distance before the start");
        }
        for (std::uint32_t i = 0U; i < length; ++i) {
          out.push_back(out[out.size() - distance]);
        }
      }
    }
  }
  r.Align();
  if (Be32(z, r.Byte()) != Adler32(out.data(), out.size())) {
    throw std::runtime_error("Adler-32 mismatch");
  }
  return out;
}

/// Decodes our PNG back to RGB; checks signature, chunk CRCs and IHDR.
std::vector<std::uint8_t> DecodePng(const std::string& png, int& width, int& height) {
  if (png.substr(0, 8) != std::string("\x89PNG\r\n\x1a\n", 8U)) {
    throw std::runtime_error("signature");
  }
  std::size_t at = 8U;
  std::string idat;
  bool end = false;
  while (!end) {
    const std::uint32_t len = Be32(png, at);
    const std::string type = png.substr(at + 4U, 4U);
    const std::string body = png.substr(at + 4U, 4U + len);
    if (Be32(png, at + 8U + len) != Crc32(reinterpret_cast<const std::uint8_t*>(body.data()), body.size())) {
      throw std::runtime_error("CRC of chunk " + type);
    }
    if (type == "IHDR") {
      width = static_cast<int>(Be32(png, at + 8U));
      height = static_cast<int>(Be32(png, at + 12U));
      if (png.substr(at + 16U, 5U) != std::string("\x08\x02\x00\x00\x00", 5U)) {
        throw std::runtime_error("not 8-bit RGB");
      }
    } else if (type == "IDAT") {
      idat += png.substr(at + 8U, len);
    } else if (type == "IEND") {
      end = true;
    }
    at += 12U + len;
  }
  if (at != png.size()) {
    throw std::runtime_error("bytes after IEND");
  }
  const std::vector<std::uint8_t> raw = Inflate(idat);
  const std::size_t stride = static_cast<std::size_t>(width) * 3U;
  if (raw.size() != (stride + 1U) * static_cast<std::size_t>(height)) {
    throw std::runtime_error("decoded size");
  }
  std::vector<std::uint8_t> rgb(stride * static_cast<std::size_t>(height));
  for (std::size_t y = 0U; y < static_cast<std::size_t>(height); ++y) {
    const std::uint8_t filter = raw[y * (stride + 1U)];
    for (std::size_t i = 0U; i < stride; ++i) {
      const std::uint8_t x = raw[y * (stride + 1U) + 1U + i];
      const std::uint8_t left = (i >= 3U) ? rgb[y * stride + i - 3U] : 0U;
      const std::uint8_t up = (y > 0U) ? rgb[(y - 1U) * stride + i] : 0U;
      if (filter == 1U) {
        rgb[y * stride + i] = static_cast<std::uint8_t>(x + left);
      } else if (filter == 2U) {
        rgb[y * stride + i] = static_cast<std::uint8_t>(x + up);
      } else if (filter == 0U) {
        rgb[y * stride + i] = x;
      } else {
        throw std::runtime_error("unexpected filter");
      }
    }
  }
  return rgb;
}

// [utest->req~sim.plots~1]
TEST(PlotTest, GivenTheStandardCheckInputs_WhenChecksumming_ThenCrc32AndAdler32MatchThePublishedValues) {
  Trace("req~sim.plots~1");
  const std::string check = "123456789";
  EXPECT_EQ(Crc32(reinterpret_cast<const std::uint8_t*>(check.data()), check.size()), 0xCBF43926U);
  const std::string wiki = "Wikipedia";
  EXPECT_EQ(Adler32(reinterpret_cast<const std::uint8_t*>(wiki.data()), wiki.size()), 0x11E60398U);
  // The IEND chunk's CRC every PNG file ends with.
  const std::string iend = "IEND";
  EXPECT_EQ(Crc32(reinterpret_cast<const std::uint8_t*>(iend.data()), iend.size()), 0xAE426082U);
}

// [utest->req~sim.plots~1]
TEST(PlotTest, GivenAnImageWithRunsNoiseAndText_WhenEncoded_ThenDecodingGivesTheSamePixelsAndRunsCompress) {
  Trace("req~sim.plots~1");
  Image img(301, 97, Rgb{255U, 255U, 255U});
  img.FillRect(10, 10, 200, 60, Rgb{31U, 119U, 180U});
  img.FillRect(50, 20, 250, 90, Rgb{214U, 39U, 40U}, 0.3);
  img.Line(0.0, 96.0, 300.0, 0.0, Rgb{0U, 0U, 0U}, 2, true);
  img.Text(5, 70, "Fig6a 0.25 mm (d) -+/:=%", 1, Rgb{0U, 0U, 0U});
  img.TextUp(290, 90, "ERROR MM", 1, Rgb{0U, 0U, 0U});
  std::uint32_t state = 1U;
  for (int x = 0; x < 40; ++x) {  // an incompressible patch
    state = state * 1664525U + 1013904223U;
    img.Set(260 + x % 20, 5 + x / 20, Rgb{static_cast<std::uint8_t>(state >> 24U),
                                         static_cast<std::uint8_t>(state >> 16U), static_cast<std::uint8_t>(state >> 8U)});
  }
  const std::string png = EncodePng(img);
  int w = 0;
  int h = 0;
  std::vector<std::uint8_t> rgb;
  ASSERT_NO_THROW(rgb = DecodePng(png, w, h));
  EXPECT_EQ(w, 301);
  EXPECT_EQ(h, 97);
  EXPECT_EQ(rgb, img.Pixels());
  EXPECT_LT(png.size(), img.Pixels().size() / 4U);  // runs of equal bytes are matched
  // Blending: 30 % red over blue and over white.
  const Rgb over_blue = img.At(100, 40);
  EXPECT_EQ(over_blue.r, static_cast<std::uint8_t>(std::lround(31.0 + 0.3 * (214.0 - 31.0))));
  const Rgb over_white = img.At(240, 80);
  EXPECT_EQ(over_white.g, static_cast<std::uint8_t>(std::lround(255.0 + 0.3 * (39.0 - 255.0))));
  // Text leaves ink; out-of-image pixels are ignored.
  EXPECT_EQ(Image::TextWidth("abc", 2), 36);
  img.Set(-1, 5, Rgb{});
  img.Set(5, 1000, Rgb{});
}

// [utest->req~sim.plots~1]
TEST(PlotTest, GivenLineAndBarFigures_WhenRendered_ThenCurvesBandsBarsAndLegendAreDrawnInTheirColours) {
  Trace("req~sim.plots~1");
  const Rgb blue{31U, 119U, 180U};
  const Rgb orange{255U, 127U, 14U};
  Figure fig;
  fig.title = "test";
  fig.columns = 2;
  Panel line;
  line.title = "line";
  line.x_label = "x";
  line.y_label = "y";
  Series s;
  s.label = "a";
  s.color = blue;
  s.x = {5.0, 10.0, 50.0};
  s.y = {1.0, 0.5, 0.2};
  s.lo = {0.8, 0.4, 0.1};
  s.hi = {1.2, 0.6, 0.3};
  line.series.push_back(s);
  Series dashed = s;
  dashed.label = "b";
  dashed.color = orange;
  dashed.dashed = true;
  dashed.y = {2.0, std::nan(""), -1.0};  // left out: not finite, not positive on a log axis
  line.series.push_back(dashed);
  Panel bars;
  bars.title = "bars";
  bars.log_y = false;
  bars.categories = {"tsai", "park"};
  Series b1 = s;
  b1.y = {3.0, 4.0};
  b1.lo = {2.0, 3.0};
  b1.hi = {4.0, 5.0};
  bars.series.push_back(b1);
  fig.panels = {line, bars};
  const Image img = Render(fig);
  EXPECT_EQ(img.Width(), 2 * fig.panel_width);
  const auto count = [&img](Rgb c, int x0, int x1) {
    int n = 0;
    for (int y = 0; y < img.Height(); ++y) {
      for (int x = x0; x < x1; ++x) {
        const Rgb p = img.At(x, y);
        n += ((p.r == c.r) && (p.g == c.g) && (p.b == c.b)) ? 1 : 0;
      }
    }
    return n;
  };
  EXPECT_GT(count(blue, 0, fig.panel_width), 200);   // curve and markers
  EXPECT_GT(count(orange, 0, img.Width()), 20);      // the legend's dashed sample
  EXPECT_GT(count(blue, fig.panel_width, img.Width()), 2000);  // two filled bars
  int w = 0;
  int h = 0;
  EXPECT_EQ(DecodePng(EncodePng(img), w, h), img.Pixels());
}

// [utest->req~sim.plots~1]
TEST(PlotTest, GivenEmptyConstantOrUnusableData_WhenRendered_ThenAxesStillDrawAndUnknownCharactersShowAsQuestionMarks) {
  Trace("req~sim.plots~1");
  Figure fig;
  fig.title = "edge cases @";
  fig.columns = 2;
  Panel empty;  // no series at all: default axes
  empty.title = "empty";
  Panel constant;  // one value: a one-decade log axis around it
  Series c;
  c.label = "c";
  c.color = Rgb{10U, 20U, 30U};
  c.x = {1.0, 2.0};
  c.y = {1.0, 1.0};
  constant.series.push_back(c);
  Panel nan_only;
  Series n;
  n.x = {1.0};
  n.y = {std::nan("")};
  nan_only.series.push_back(n);
  Panel bars;  // more categories than values, a NaN bar
  bars.categories = {"a", "b", "c"};
  Series b;
  b.color = Rgb{200U, 0U, 0U};
  b.y = {2.0, std::nan("")};
  bars.series.push_back(b);
  fig.panels = {empty, constant, nan_only, bars};
  const Image img = Render(fig);
  EXPECT_EQ(img.Height(), 36 + 2 * fig.panel_height + 30);
  int w = 0;
  int h = 0;
  EXPECT_EQ(DecodePng(EncodePng(img), w, h), img.Pixels());
  // '@' is not in the font: drawn as '?', which differs from a blank.
  Image a(12, 8, Rgb{255U, 255U, 255U});
  a.Text(0, 0, "@", 1, Rgb{});
  Image q(12, 8, Rgb{255U, 255U, 255U});
  q.Text(0, 0, "?", 1, Rgb{});
  EXPECT_EQ(a.Pixels(), q.Pixels());
  EXPECT_NE(a.Pixels(), Image(12, 8, Rgb{255U, 255U, 255U}).Pixels());
}

// [utest->req~sim.plots~1]
TEST(PlotTest, GivenPunctuationAfterTheLettersOrAFigureWithoutPanels_WhenDrawn_ThenItsOwnGlyphAndNoLegend) {
  Trace("req~sim.plots~1");
  // '|' sorts after 'z' and is in the font: drawn as its own glyph (the middle
  // column of the cell), neither upper-cased nor the '?' of an unknown character.
  const Rgb white{255U, 255U, 255U};
  Image bar(6, 7, white);
  bar.Text(0, 0, "|", 1, Rgb{});
  for (int y = 0; y < 7; ++y) {
    for (int x = 0; x < 6; ++x) {
      const Rgb c = bar.At(x, y);
      const bool black = (c.r == 0U) && (c.g == 0U) && (c.b == 0U);
      EXPECT_EQ(black, x == 2) << x << "," << y;
    }
  }
  Image q(6, 7, white);
  q.Text(0, 0, "?", 1, Rgb{});
  EXPECT_NE(bar.Pixels(), q.Pixels());
  // No panels: one panel's height of blank space and no legend, only the title drawn.
  Figure fig;
  fig.title = "none";
  const Image img = Render(fig);
  EXPECT_EQ(img.Width(), fig.columns * fig.panel_width);
  EXPECT_EQ(img.Height(), 36 + fig.panel_height + 30);
  bool title = false;
  for (int y = 0; y < img.Height(); ++y) {
    for (int x = 0; x < img.Width(); ++x) {
      const Rgb c = img.At(x, y);
      const bool blank = (c.r == 255U) && (c.g == 255U) && (c.b == 255U);
      if (y < 36) {
        title = title || !blank;
      } else {
        ASSERT_TRUE(blank) << x << "," << y;
      }
    }
  }
  EXPECT_TRUE(title);
}

}  // namespace
}  // namespace sawcal::plot
