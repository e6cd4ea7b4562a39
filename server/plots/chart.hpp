#pragma once
// A small SVG chart engine: nice ticks, linear or log axes, per-pixel decimation, legends.
// Pure string output, no I/O: the server and the benchmarks share it.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "plots/ticks.hpp"

namespace smcsim::plots {

/// Okabe-Ito colours, distinguishable with the common colour-vision deficiencies.
inline constexpr const char* kPalette[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7",
                                           "#E69F00", "#56B4E9", "#000000", "#F0E442"};

struct Point {
  double x;
  double y;
};

/// Per pixel column keeps the first, the minimum, the maximum and the last point of a series
/// whose x is increasing (a time series), in their original order: the envelope of a
/// chattering signal survives any decimation. `x0`..`x1` maps onto `columns` columns.
/// `y(i)` gives sample i, so derived series (errors, norms) need no temporary of trace size.
template <class Y>
std::vector<Point> decimate_columns_by(std::span<const double> x, const Y& y, double x0, double x1,
                                       std::size_t columns);
std::vector<Point> decimate_columns(std::span<const double> x, std::span<const double> y, double x0,
                                    double x1, std::size_t columns);

/// For a log-x axis (a spectrum), x(i) increasing: per pixel column of log10 x over [x0, x1]
/// (0 < x0 < x1), the sample with the largest y, so that every peak survives on a log-y axis
/// too; samples with x <= 0 are left out. Few samples (at most 2 per column) are all kept.
template <class X, class Y>
std::vector<Point> decimate_log_columns_by(std::size_t n, const X& x, const Y& y, double x0,
                                           double x1, std::size_t columns);

/// For paths (x not monotone): keeps every sample when there are few, else per index bucket the
/// first, last and extreme points in x and y, in their original order.
template <class X, class Y>
std::vector<Point> decimate_path_by(std::size_t n, const X& x, const Y& y, std::size_t buckets);
std::vector<Point> decimate_path(std::span<const double> x, std::span<const double> y,
                                 std::size_t buckets);

struct Series {
  std::string name;
  std::vector<Point> points;
  const char* colour = kPalette[0];
  double width = 1.5;
  bool dashed = false;
  bool markers = false;  ///< start (circle) and end (square) markers
  bool dots = false;     ///< a dot at every point (sweep results)
  bool line = true;      ///< false: dots only, no connecting line
  bool fit = true;       ///< the axes range over it (false: a guide such as a sliding line)
};

/// A horizontal or vertical reference line with a label. The axes leave room around it (it
/// never lies on the frame); its label goes where no data is: next to the line inside the plot
/// area, else in the right margin (horizontal) or the legend (vertical).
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
  bool log_x = false;  ///< decades on x (a log-spaced sweep); tight to the data
  /// Non-empty: a categorical x axis, category i at x = i (a sweep over controller types).
  std::vector<std::string> x_categories;
};

/// The chart as an SVG fragment placed at (x, y) with the given size in pixels: a
/// <g class="chart" data-size="w h"> holding <g class="xticks"> and <g class="yticks"> (the
/// tick labels), <g class="legend"> and <text class="ref-label"> for the tests to find. The
/// legend goes to the corner or edge of the plot area with no data under it, else below the
/// plot. A dense series (one that reverses about every pixel column: a chattering torque) is
/// drawn before the others, the widest band first, and translucent when other series share the
/// plot, so that none hides another.
std::string render_chart(const Chart& chart, double x, double y, double width, double height);

/// A complete SVG 1.1 document around `content`.
std::string svg_document(double width, double height, const std::string& title,
                         const std::string& content);

/// Text with &, <, >, " and ' escaped for XML, and invalid UTF-8 replaced.
std::string xml_escape(const std::string& text);

// ---- template definitions -------------------------------------------------------------------

template <class Y>
std::vector<Point> decimate_columns_by(std::span<const double> x, const Y& y, double x0, double x1,
                                       std::size_t columns) {
  const std::size_t n = x.size();
  std::vector<Point> out;
  if (n == 0) return out;
  if (n <= 4 * columns || !(x1 > x0)) {
    out.reserve(n);
    for (std::size_t i = 0; i < n; ++i) out.push_back({x[i], y(i)});
    return out;
  }
  out.reserve(4 * columns + 4);
  const double scale = static_cast<double>(columns) / (x1 - x0);
  const auto column_of = [&](double v) {
    const double c = std::floor((v - x0) * scale);
    return static_cast<long>(std::clamp(c, 0.0, static_cast<double>(columns - 1)));
  };
  std::size_t first = 0, lo = 0, hi = 0, last = 0;
  double y_lo = y(0), y_hi = y_lo;
  long current = column_of(x[0]);
  const auto flush = [&] {
    std::size_t idx[4] = {first, lo, hi, last};
    std::sort(idx, idx + 4);
    for (int k = 0; k < 4; ++k) {
      if (k > 0 && idx[k] == idx[k - 1]) continue;
      out.push_back({x[idx[k]], y(idx[k])});
    }
  };
  for (std::size_t i = 0; i < n; ++i) {
    const long c = column_of(x[i]);
    const double v = y(i);
    if (c != current) {
      flush();
      current = c;
      first = lo = hi = i;
      y_lo = y_hi = v;
    }
    if (v < y_lo) {
      lo = i;
      y_lo = v;
    }
    if (v > y_hi) {
      hi = i;
      y_hi = v;
    }
    last = i;
  }
  flush();
  return out;
}

template <class X, class Y>
std::vector<Point> decimate_log_columns_by(std::size_t n, const X& x, const Y& y, double x0,
                                           double x1, std::size_t columns) {
  std::vector<Point> out;
  const bool all = n <= 2 * columns || !(x0 > 0.0) || !(x1 > x0) || columns == 0;
  const double l0 = all ? 0.0 : std::log10(x0);
  const double scale = all ? 0.0 : static_cast<double>(columns) / (std::log10(x1) - l0);
  long current = -1;
  Point best{0.0, 0.0};
  for (std::size_t i = 0; i < n; ++i) {
    const double xi = x(i);
    if (!(xi > 0.0)) continue;
    const double yi = y(i);
    if (all) {
      out.push_back({xi, yi});
      continue;
    }
    const long c = static_cast<long>(std::clamp(std::floor((std::log10(xi) - l0) * scale), 0.0,
                                                static_cast<double>(columns - 1)));
    if (c != current) {
      if (current >= 0) out.push_back(best);
      current = c;
      best = {xi, yi};
    } else if (yi > best.y) {
      best = {xi, yi};
    }
  }
  if (!all && current >= 0) out.push_back(best);
  return out;
}

template <class X, class Y>
std::vector<Point> decimate_path_by(std::size_t n, const X& x, const Y& y, std::size_t buckets) {
  std::vector<Point> out;
  if (n <= 6 * buckets) {
    for (std::size_t i = 0; i < n; ++i) out.push_back({x(i), y(i)});
    return out;
  }
  const std::size_t size = (n + buckets - 1) / buckets;
  for (std::size_t start = 0; start < n; start += size) {
    const std::size_t end = std::min(n, start + size);
    std::size_t idx[6] = {start, end - 1, start, start, start, start};
    double x_lo = x(start), x_hi = x_lo, y_lo = y(start), y_hi = y_lo;
    for (std::size_t i = start; i < end; ++i) {
      const double xi = x(i), yi = y(i);
      if (xi < x_lo) {
        x_lo = xi;
        idx[2] = i;
      }
      if (xi > x_hi) {
        x_hi = xi;
        idx[3] = i;
      }
      if (yi < y_lo) {
        y_lo = yi;
        idx[4] = i;
      }
      if (yi > y_hi) {
        y_hi = yi;
        idx[5] = i;
      }
    }
    std::sort(idx, idx + 6);
    for (int k = 0; k < 6; ++k) {
      if (k > 0 && idx[k] == idx[k - 1]) continue;
      out.push_back({x(idx[k]), y(idx[k])});
    }
  }
  return out;
}

}  // namespace smcsim::plots
