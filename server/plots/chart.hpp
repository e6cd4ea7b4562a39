#pragma once
// A small SVG chart engine: nice ticks, linear or log axes, per-pixel decimation, legends.
// Pure string output, no I/O: the server and the benchmarks share it.

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace smcsim::plots {

/// Okabe-Ito colours, distinguishable with the common colour-vision deficiencies.
inline constexpr const char* kPalette[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7",
                                           "#E69F00", "#56B4E9", "#000000", "#F0E442"};

/// Tick positions with steps of 1, 2 or 5 times a power of ten covering [lo, hi], at most
/// about `max_ticks` of them. A degenerate range (lo == hi) is widened around its value.
std::vector<double> nice_ticks(double lo, double hi, int max_ticks = 10);

/// The step nice_ticks() chose, for formatting labels with the right number of decimals.
double nice_step(double lo, double hi, int max_ticks = 10);

/// Tick label text: as few digits as the step needs; exponent form for very large/small values.
std::string tick_label(double value, double step);

struct Point {
  double x;
  double y;
};

/// Per pixel column keeps the first, the minimum, the maximum and the last point of a series
/// whose x is increasing (a time series), in their original order: the envelope of a
/// chattering signal survives any decimation. `x0`..`x1` maps onto `columns` columns.
std::vector<Point> decimate_columns(std::span<const double> x, std::span<const double> y, double x0,
                                    double x1, std::size_t columns);

/// For paths (x not monotone): keeps every sample when there are few, else per index bucket the
/// first, last and extreme points in x and y, in their original order.
std::vector<Point> decimate_path(std::span<const double> x, std::span<const double> y,
                                 std::size_t buckets);

struct Series {
  std::string name;
  std::vector<Point> points;
  const char* colour = kPalette[0];
  double width = 1.5;
  bool dashed = false;
  bool markers = false;  ///< start (circle) and end (square) markers
  bool fit = true;       ///< the axes range over it (false: a guide such as a sliding line)
};

/// A horizontal or vertical reference line with a label.
struct RefLine {
  double value;
  std::string label;
  bool vertical = false;
};

struct Chart {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::vector<Series> series;
  std::vector<RefLine> ref_lines;
  std::vector<Series> background;  ///< drawn first in grey, not in the legend or the range
  bool equal_aspect = false;       ///< same metres per pixel on both axes
  bool tight_x = true;             ///< x axis spans exactly the data (time), else nice bounds
  bool log_y = false;
};

/// The chart as an SVG fragment (a <g>) placed at (x, y) with the given size in pixels.
std::string render_chart(const Chart& chart, double x, double y, double width, double height);

/// A complete SVG 1.1 document around `content`.
std::string svg_document(double width, double height, const std::string& title,
                         const std::string& content);

/// Text with &, <, >, " and ' escaped for XML, and invalid UTF-8 replaced.
std::string xml_escape(const std::string& text);

}  // namespace smcsim::plots
