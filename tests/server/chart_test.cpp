#include "plots/chart.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "ranges.hpp"
#include "svg_axes.hpp"

namespace smcsim::plots {
namespace {

using smcsim::testing::num_text;
using smcsim::testing::random_range;

TEST(Chart, ColumnDecimationKeepsEachColumnsExtremaInOrder) {
  // A chattering signal of 1e6 samples: ±50 alternating with a slow drift.
  const std::size_t n = 1'000'000;
  std::vector<double> t(n), y(n);
  for (std::size_t i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) * 1e-6;
    y[i] = (i % 2 == 0 ? 50.0 : -50.0) + 1e-3 * static_cast<double>(i % 1000);
  }
  y[123456] = 80.0;  // a single spike must survive
  const std::vector<Point> kept = decimate_columns(t, y, t.front(), t.back(), 800);
  EXPECT_LE(kept.size(), 4u * 800u);
  double max_kept = -1e9, min_kept = 1e9;
  for (std::size_t i = 1; i < kept.size(); ++i) EXPECT_LE(kept[i - 1].x, kept[i].x);
  for (const Point& p : kept) {
    max_kept = std::max(max_kept, p.y);
    min_kept = std::min(min_kept, p.y);
  }
  EXPECT_EQ(max_kept, 80.0);
  EXPECT_EQ(min_kept, *std::min_element(y.begin(), y.end()));
  EXPECT_EQ(kept.front().x, t.front());
  EXPECT_EQ(kept.back().x, t.back());
  // Per column: the first and last samples and the extremes are all there.
  const double col = (t.back() - t.front()) / 800;
  for (int c = 0; c < 800; c += 97) {
    double lo = 1e9, hi = -1e9, klo = 1e9, khi = -1e9;
    for (std::size_t i = 0; i < n; ++i) {
      if (static_cast<int>(std::min(799.0, std::floor(t[i] / col))) != c) continue;
      lo = std::min(lo, y[i]);
      hi = std::max(hi, y[i]);
    }
    for (const Point& p : kept) {
      if (static_cast<int>(std::min(799.0, std::floor(p.x / col))) != c) continue;
      klo = std::min(klo, p.y);
      khi = std::max(khi, p.y);
    }
    EXPECT_EQ(klo, lo) << "column " << c;
    EXPECT_EQ(khi, hi) << "column " << c;
  }
}

TEST(Chart, LogColumnDecimationKeepsEveryColumnsPeak) {
  // A spectrum-like series: 500000 bins of 0.01 Hz, falling as 1/f, with two narrow peaks.
  const std::size_t n = 500'000;
  const auto f = [](std::size_t i) { return 0.01 * static_cast<double>(i + 1); };
  const auto p = [&](std::size_t i) { return i == 123'456 ? 1e3 : i == 7 ? 50.0 : 1.0 / f(i); };
  const std::vector<Point> kept = decimate_log_columns_by(n, f, p, f(0), f(n - 1), 700);
  EXPECT_LE(kept.size(), 700u);
  for (std::size_t i = 1; i < kept.size(); ++i) EXPECT_LT(kept[i - 1].x, kept[i].x);
  const auto has = [&](double x, double y) {
    return std::any_of(kept.begin(), kept.end(),
                       [&](const Point& q) { return q.x == x && q.y == y; });
  };
  EXPECT_TRUE(has(f(123'456), 1e3));
  EXPECT_TRUE(has(f(7), 50.0));
  EXPECT_TRUE(has(f(0), p(0)));  // the first bins are wider than a column: all kept
  EXPECT_TRUE(has(f(1), p(1)));
  // Few samples, or x <= 0: kept as they are, non-positive x left out.
  const std::vector<double> x{0.0, 1.0, 10.0};
  const std::vector<Point> few = decimate_log_columns_by(
      3, [&](std::size_t i) { return x[i]; }, [](std::size_t) { return 1.0; }, 1.0, 10.0, 700);
  ASSERT_EQ(few.size(), 2u);
  EXPECT_EQ(few[0].x, 1.0);
}

TEST(Chart, ATightLogAxisLabelsOnlyTheDecadesInsideIt) {
  // 0.2 Hz .. 500 Hz: 1, 10 and 100 are inside; 0.1 and 1000 are not and must not be drawn
  // (the decade below the range used to be labelled at the axis' left end).
  Chart c;
  c.log_x = true;
  Series s;
  for (double f = 0.2; f <= 500.0; f *= 1.5) s.points.push_back({f, 3.0 + std::sin(f)});
  c.series.push_back(s);
  const std::string svg = render_chart(c, 0, 0, 800, 500);
  for (const char* label : {">1</text>", ">10</text>", ">100</text>"}) {
    EXPECT_NE(svg.find(label), std::string::npos) << label;
  }
  for (const char* label : {">0.1</text>", ">1000</text>"}) {
    EXPECT_EQ(svg.find(label), std::string::npos) << label;
  }
}

TEST(Chart, ShortSeriesAreNotDecimated) {
  std::vector<double> t{0, 1, 2}, y{3, 1, 2};
  EXPECT_EQ(decimate_columns(t, y, 0, 2, 800).size(), 3u);
  EXPECT_TRUE(decimate_columns({}, {}, 0, 1, 800).empty());
}

TEST(Chart, PathDecimationKeepsTheBoundingBox) {
  std::vector<double> x(200000), y(200000);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double a = 2 * 3.141592653589793 * static_cast<double>(i) / 200000.0;
    x[i] = std::cos(a);
    y[i] = std::sin(3 * a);
  }
  const std::vector<Point> kept = decimate_path(x, y, 1000);
  EXPECT_LE(kept.size(), 6000u);
  double xmin = 1, xmax = -1, ymin = 1, ymax = -1;
  for (const Point& p : kept) {
    xmin = std::min(xmin, p.x);
    xmax = std::max(xmax, p.x);
    ymin = std::min(ymin, p.y);
    ymax = std::max(ymax, p.y);
  }
  EXPECT_EQ(xmax, *std::max_element(x.begin(), x.end()));
  EXPECT_EQ(xmin, *std::min_element(x.begin(), x.end()));
  EXPECT_EQ(ymax, *std::max_element(y.begin(), y.end()));
  EXPECT_EQ(ymin, *std::min_element(y.begin(), y.end()));
}

TEST(Chart, XmlEscapeHandlesMarkupAndBrokenUtf8) {
  EXPECT_EQ(xml_escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
  EXPECT_EQ(xml_escape("τ0 = 50 N·m"), "τ0 = 50 N·m");
  EXPECT_EQ(xml_escape("bad \xC3 byte"), "bad \xEF\xBF\xBD byte");
  EXPECT_EQ(xml_escape(std::string("nul\x01") + "x"), "nul x");
}

// Random charts as the plots build them (time series, paths, sweeps; linear and log; tiny,
// huge, negative, constant and one-sample data; reference lines), at random sizes from 200 to
// 4000 px, read back from the SVG: every axis keeps its guarantee. 250 charts, fixed seed.
TEST(Chart, EveryChartOfAnySizeAndDataHasReadableAxes) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int n = 0; n < 250; ++n) {
    Chart c;
    c.title = "chart " + std::to_string(n);
    c.x_label = "t (s)";
    c.y_label = "value (N·m)";
    c.tight_x = n % 3 != 0;
    c.log_y = n % 7 == 0;
    c.log_x = !c.tight_x && n % 5 == 0;
    c.equal_aspect = !c.tight_x && !c.log_x && !c.log_y && n % 4 == 0;
    const auto [x0, x1] = random_range(rng);
    const auto [y0, y1] = random_range(rng);
    const std::size_t samples = n % 11 == 0 ? 1 : 2 + static_cast<std::size_t>(u01(rng) * 300);
    Series s;
    s.name = "series";
    for (std::size_t i = 0; i < samples; ++i) {
      const double f =
          samples == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(samples - 1);
      double x = x0 + f * (x1 - x0), y = y0 + (y1 - y0) * (0.5 + 0.5 * std::sin(9.0 * f));
      if (c.log_x) x = std::abs(x) + 1e-300;
      if (c.log_y) y = std::abs(y) + 1e-300;
      s.points.push_back({x, y});
    }
    c.series.push_back(s);
    if (n % 2 == 0) c.ref_lines.push_back({c.log_y ? std::abs(y1) + 1e-300 : y1, "limit"});
    const double w = 200.0 * std::pow(20.0, u01(rng)), h = 200.0 * std::pow(20.0, u01(rng));
    const std::string svg = svg_document(w, h, "t", render_chart(c, 0, 0, w, h));
    smcsim::testing::expect_readable_axes(svg, w, h, "case " + std::to_string(n));
    if (HasFailure()) {
      ADD_FAILURE() << "x [" << num_text(x0) << ", " << num_text(x1) << "] y [" << num_text(y0)
                    << ", " << num_text(y1) << "] " << num_text(w) << "x" << num_text(h)
                    << " samples " << samples << "\n"
                    << svg.substr(svg.find("<g class=\"xticks"), 700);
      break;
    }
  }
}

// The chattering torque of the ideal law fills the band between -tau0 and +tau0 exactly.
Chart chattering_torque() {
  Chart c;
  c.title = "Torque, joint 1";
  c.x_label = "t (s)";
  c.y_label = "tau1 (N·m)";
  Series s;
  s.name = "tau1";
  for (int i = 0; i <= 3000; ++i) s.points.push_back({i * 1e-3, i % 2 == 0 ? 50.0 : -50.0});
  c.series.push_back(s);
  c.ref_lines.push_back({50.0, "+tau0 = 50 N·m"});
  c.ref_lines.push_back({-50.0, "-tau0 = -50 N·m"});
  return c;
}

TEST(Chart, ReferenceLinesGetHeadroomAndTheirLabelsAndTheLegendAvoidTheData) {
  for (const auto& [w, h] : {std::pair{800.0, 250.0}, std::pair{800.0, 500.0},
                             std::pair{400.0, 382.0}, std::pair{200.0, 200.0}}) {
    const std::string svg = svg_document(w, h, "t", render_chart(chattering_torque(), 0, 0, w, h));
    const std::string where = std::to_string(w) + "x" + std::to_string(h);
    smcsim::testing::expect_clear_annotations(svg, where);
    smcsim::testing::expect_readable_axes(svg, w, h, where);
    EXPECT_NE(svg.find("+tau0 = 50 N·m"), std::string::npos) << where;
    EXPECT_NE(svg.find("-tau0 = -50 N·m"), std::string::npos) << where;
  }
  // A threshold line the data crosses everywhere (||s|| of a run that loses the circle): its
  // label still finds a free place or goes beside the plot.
  Chart sliding;
  sliding.title = "Sliding variable";
  Series norm;
  norm.name = "||s||";
  for (int i = 0; i <= 2000; ++i)
    norm.points.push_back({i * 1e-3, 8.0 * std::abs(std::sin(i * 0.05))});
  sliding.series.push_back(norm);
  sliding.ref_lines.push_back({0.1, "reach threshold"});
  sliding.ref_lines.push_back({0.0, "reached", true});
  const std::string svg = svg_document(800, 500, "t", render_chart(sliding, 0, 0, 800, 500));
  smcsim::testing::expect_clear_annotations(svg, "sliding");
  EXPECT_NE(svg.find("reach threshold"), std::string::npos);
  EXPECT_NE(svg.find("reached"), std::string::npos);
}

TEST(Chart, TheLegendTakesACornerWithoutData) {
  // A band over the whole height of the right half (padded by 4 % to exactly ±100, too little
  // for the legend above it): the usual top-right corner is taken.
  Chart c;
  Series s;
  s.name = "band";
  for (int i = 0; i <= 2000; ++i) {
    const double x = i * 0.05;
    s.points.push_back({x, x < 50 ? 0.0 : (i % 2 == 0 ? -92.0 : 92.0)});
  }
  c.series.push_back(s);
  Series zero;  // a second series, so that there is a legend
  zero.name = "zero";
  zero.colour = kPalette[1];
  zero.points = {{0.0, 0.0}, {50.0, 0.0}};
  c.series.push_back(zero);
  const std::string svg = svg_document(800, 500, "t", render_chart(c, 0, 0, 800, 500));
  smcsim::testing::expect_clear_annotations(svg, "band");
  const auto charts = smcsim::testing::parse_charts(svg);
  ASSERT_EQ(charts.size(), 1u);
  ASSERT_EQ(charts[0].legends.size(), 1u);
  const smcsim::testing::Rect& legend = charts[0].legends[0];
  const smcsim::testing::Rect& plot = charts[0].plot;
  EXPECT_LT(legend.x1, (plot.x0 + plot.x1) / 2) << "legend over the band";
}

TEST(Chart, ACategoricalAxisHasADotAndALabelPerCategory) {
  Chart c;
  c.x_categories = {"unit_vector", "super_twisting", "computed_torque"};
  Series s;
  s.name = "rms_ee_error";
  s.dots = true;
  s.line = false;
  s.points = {{0, 1.2e-3}, {1, 0.8e-3}, {2, 4e-3}};
  c.series.push_back(s);
  const std::string svg = svg_document(800, 500, "t", render_chart(c, 0, 0, 800, 500));
  const auto charts = smcsim::testing::parse_charts(svg);
  ASSERT_EQ(charts.size(), 1u);
  EXPECT_TRUE(charts[0].categorical_x);
  ASSERT_EQ(charts[0].x_ticks.size(), 3u);
  EXPECT_EQ(charts[0].x_ticks[1].text, "super_twisting");
  EXPECT_EQ(smcsim::testing::occurrences(svg, "<circle"), 3u);
  smcsim::testing::expect_readable_axes(svg, 800, 500, "categorical");
  // Many long categories on a small plot: thinned and cut, never overlapping.
  c.x_categories.clear();
  s.points.clear();
  for (int i = 0; i < 40; ++i) {
    c.x_categories.push_back("{\"type\":\"componentwise\",\"tau0\":[" + std::to_string(i) + ",5]}");
    s.points.push_back({static_cast<double>(i), 1.0 + i});
  }
  c.series = {s};
  const std::string many = svg_document(300, 200, "t", render_chart(c, 0, 0, 300, 200));
  smcsim::testing::expect_readable_axes(many, 300, 200, "40 categories");
}

TEST(Chart, ADenseSeriesIsDrawnTranslucentAndBehindTheOthers) {
  Chart c = chattering_torque();
  Series smooth;
  smooth.name = "boundary layer";
  for (int i = 0; i <= 3000; ++i) smooth.points.push_back({i * 1e-3, 20.0 * std::sin(i * 0.01)});
  c.series.insert(c.series.begin(), smooth);  // listed first, drawn last
  const std::string svg = svg_document(800, 500, "t", render_chart(c, 0, 0, 800, 500));
  const std::size_t dense = svg.find("stroke-opacity=\"0.6\"");
  ASSERT_NE(dense, std::string::npos);
  const std::size_t blue = svg.find("<polyline fill=\"none\" stroke=\"#0072B2\"");
  ASSERT_NE(blue, std::string::npos);
  // Both series use palette colour 0 here: the smooth one is the opaque polyline after the band.
  EXPECT_NE(svg.find("<polyline", dense), std::string::npos);
  EXPECT_EQ(svg.find("stroke-opacity", svg.find("<polyline", dense + 1)), std::string::npos);
}

}  // namespace
}  // namespace smcsim::plots
