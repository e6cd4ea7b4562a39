#pragma once
// An SVG drawn by a real renderer: rsvg-convert (Debian's librsvg2-bin) turns it into a PNG,
// which is decoded here (zlib) to see that something was drawn: several colours, and more than
// a sliver of the picture off the background.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "temp_dir.hpp"

namespace smcsim::testing {

struct Image {
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint32_t> rgba;  // row by row
};

inline std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

/// Decodes an 8-bit RGB or RGBA, non-interlaced PNG (what rsvg-convert writes); false otherwise.
inline bool decode_png(const std::string& bytes, Image& image) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  if (bytes.size() < 33 || bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) return false;
  std::string idat;
  std::size_t channels = 0;
  for (std::size_t at = 8; at + 12 <= bytes.size();) {
    const std::uint32_t length = be32(p + at);
    const std::string type = bytes.substr(at + 4, 4);
    if (at + 12 + length > bytes.size()) return false;
    const unsigned char* data = p + at + 8;
    if (type == "IHDR") {
      image.width = be32(data);
      image.height = be32(data + 4);
      if (data[8] != 8 || data[12] != 0 || (data[9] != 2 && data[9] != 6)) return false;
      channels = data[9] == 6 ? 4 : 3;
    } else if (type == "IDAT") {
      idat.append(reinterpret_cast<const char*>(data), length);
    }
    at += 12 + length;
  }
  if (channels == 0 || image.width == 0 || image.height == 0) return false;
  const std::size_t stride = image.width * channels;
  std::vector<unsigned char> raw((stride + 1) * image.height);
  uLongf size = static_cast<uLongf>(raw.size());
  if (uncompress(raw.data(), &size, reinterpret_cast<const Bytef*>(idat.data()),
                 static_cast<uLong>(idat.size())) != Z_OK ||
      size != raw.size()) {
    return false;
  }
  std::vector<unsigned char> previous(stride, 0), row(stride);
  image.rgba.clear();
  for (std::uint32_t y = 0; y < image.height; ++y) {
    const unsigned char filter = raw[y * (stride + 1)];
    const unsigned char* in = &raw[y * (stride + 1) + 1];
    for (std::size_t i = 0; i < stride; ++i) {
      const int a = i >= channels ? row[i - channels] : 0, b = previous[i],
                c = i >= channels ? previous[i - channels] : 0;
      int predicted = 0;
      switch (filter) {
        case 0:
          break;
        case 1:
          predicted = a;
          break;
        case 2:
          predicted = b;
          break;
        case 3:
          predicted = (a + b) / 2;
          break;
        case 4: {
          const int pa = std::abs(b - c), pb = std::abs(a - c), pc = std::abs(a + b - 2 * c);
          predicted = pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
          break;
        }
        default:
          return false;
      }
      row[i] = static_cast<unsigned char>((in[i] + predicted) & 0xFF);
    }
    for (std::size_t x = 0; x < image.width; ++x) {
      const unsigned char* px = &row[x * channels];
      image.rgba.push_back((std::uint32_t{px[0]} << 24) | (std::uint32_t{px[1]} << 16) |
                           (std::uint32_t{px[2]} << 8) | (channels == 4 ? px[3] : 0xFFu));
    }
    previous = row;
  }
  return true;
}

/// rsvg-convert is there (Debian's librsvg2-bin, in the Makefile's test packages). Without it
/// the test is skipped with a message, except under CI (the CI variable set), where it fails.
#define SMCSIM_REQUIRE_RSVG()                                                             \
  do {                                                                                    \
    if (std::system("command -v rsvg-convert > /dev/null 2>&1") != 0) {                   \
      if (std::getenv("CI") != nullptr) {                                                 \
        FAIL() << "rsvg-convert is missing under CI: `make test` installs librsvg2-bin";  \
      }                                                                                   \
      GTEST_SKIP() << "rsvg-convert is missing (Debian librsvg2-bin, installed by `make " \
                      "test`): plots not checked in a real renderer";                     \
    }                                                                                     \
  } while (false)

/// Renders `svg` with rsvg-convert and expects a decodable PNG of `width` x `height` px with at
/// least 3 colours and at least 0.5 % of its pixels unlike the top-left (background) one.
inline void expect_renders_non_blank(const std::string& svg, double width, double height,
                                     const std::string& label) {
  const TempDir dir;
  const std::string file = dir.file("plot.svg"), png = dir.file("plot.png");
  std::ofstream(file) << svg;
  ASSERT_EQ(std::system(("rsvg-convert -o '" + png + "' '" + file + "' 2>&1").c_str()), 0)
      << label << ": rsvg-convert failed";
  std::ifstream in(png, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Image image;
  ASSERT_TRUE(decode_png(bytes, image)) << label << ": not a PNG rsvg-convert would write";
  EXPECT_EQ(image.width, static_cast<std::uint32_t>(width)) << label;
  EXPECT_EQ(image.height, static_cast<std::uint32_t>(height)) << label;
  std::set<std::uint32_t> colours;
  std::size_t other = 0;
  for (const std::uint32_t c : image.rgba) {
    if (colours.size() < 16) colours.insert(c);
    other += c != image.rgba.front() ? 1u : 0u;
  }
  EXPECT_GE(colours.size(), 3u) << label << ": blank";
  EXPECT_GE(static_cast<double>(other), 0.005 * static_cast<double>(image.rgba.size()))
      << label << ": almost blank";
}

}  // namespace smcsim::testing
