#pragma once
// An SVG document is valid when xmllint parses it (well-formed XML) and rsvg-convert renders it
// to a PNG that is not empty.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "temp_dir.hpp"

namespace smcsim::testing {

inline void expect_valid_svg(const std::string& svg, const std::string& label) {
  const TempDir dir;
  const std::string file = dir.file("plot.svg");
  std::ofstream(file) << svg;
  EXPECT_EQ(std::system(("xmllint --noout '" + file + "' 2>&1").c_str()), 0) << label;
  const std::string png = dir.file("plot.png");
  EXPECT_EQ(std::system(("rsvg-convert -o '" + png + "' '" + file + "'").c_str()), 0) << label;
  EXPECT_GT(std::filesystem::exists(png) ? std::filesystem::file_size(png) : 0u, 1000u) << label;
}

}  // namespace smcsim::testing
