#include "plots/chart.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "svg_axes.hpp"

namespace smcsim::plots {
namespace {

// A step is 1, 2 or 5 times a power of ten, to 1e-6: the difference of two ticks of 3e-8
// that are 1e-14 apart keeps only about 9 digits.
bool is_125(double step) {
  const double m = step / std::pow(10.0, std::floor(std::log10(step) + 1e-6));
  return std::abs(m - 1) < 1e-6 || std::abs(m - 2) < 1e-6 || std::abs(m - 5) < 1e-6 ||
         std::abs(m - 10) < 1e-6;
}

std::string num_text(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

// Data ranges as plots meet them: tiny and huge magnitudes, negative, straddling zero, spans
// down to 1e-6 of the values, constant (lo == hi) and one sample.
std::pair<double, double> random_range(std::mt19937& rng) {
  std::uniform_real_distribution<double> exponent(-12.0, 12.0), unit(-1.0, 1.0), u01(0.0, 1.0);
  const double scale = std::pow(10.0, exponent(rng));
  const double kind = u01(rng);
  if (kind < 0.1) {  // constant, possibly zero
    const double v = kind < 0.02 ? 0.0 : unit(rng) * scale;
    return {v, v};
  }
  if (kind < 0.3) {  // a narrow span around a large value
    const double centre = unit(rng) * scale;
    const double span = std::abs(centre) * std::pow(10.0, -6.0 * u01(rng)) + 1e-300;
    return {centre, centre + span};
  }
  double lo = unit(rng) * scale, hi = unit(rng) * scale;
  if (lo > hi) std::swap(lo, hi);
  return {lo, hi};
}

// The property every axis of every plot relies on, over 3000 generated axes (fixed seed):
// lengths from what a 200 px panel leaves (about 110 px along x, 35 px along y) to 4000 px,
// linear and log, extended or tight. At least 4 ticks (3 on the short axes of panels under
// 150 px), increasing values covering the data range, a 1-2-5 step, distinct labels, and each
// label's extent inside the room given and clear of the next label.
TEST(Chart, AxisTicksAreRoundReadableAndEnoughForAnyRangeAndLength) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int n = 0; n < 3000; ++n) {
    TickRequest r;
    const auto [lo, hi] = random_range(rng);
    r.horizontal = n % 2 == 0;
    r.log = n % 5 == 0;
    r.lo = r.log ? std::abs(lo) : lo;
    r.hi = r.log ? std::abs(hi) : hi;
    if (r.log && r.lo > r.hi) std::swap(r.lo, r.hi);
    if (r.log && r.hi == 0.0) r.lo = r.hi = 1.0;  // zero has no place on a log axis
    if (r.log && r.lo == 0.0) r.lo = r.hi / 7.0;
    r.extend = n % 3 != 0;
    const double shortest = r.horizontal ? 110.0 : 35.0;
    r.length = shortest * std::pow(4000.0 / shortest, u01(rng));
    r.min_ticks = r.length < (r.horizontal ? 130.0 : 100.0) ? 3 : 4;
    r.before = r.horizontal ? 20.0 : 6.0;
    r.after = r.horizontal ? 12.0 : 6.0;
    const AxisTicks t = axis_ticks(r);
    const std::string what = std::string(r.horizontal ? "x" : "y") + (r.log ? " log" : "") +
                             " [" + num_text(r.lo) + ", " + num_text(r.hi) +
                             "] (" + num_text(r.hi - r.lo) + ") over " +
                             std::to_string(r.length) + " px, case " +
                             std::to_string(n);
    ASSERT_GE(static_cast<int>(t.values.size()), r.min_ticks) << what;
    ASSERT_EQ(t.labels.size(), t.values.size()) << what;
    EXPECT_LE(t.lo, std::min(r.lo, r.hi) + 1e-9 * std::abs(r.lo)) << what;
    EXPECT_GE(t.hi, std::max(r.lo, r.hi) - 1e-9 * std::abs(r.hi)) << what;
    for (std::size_t i = 1; i < t.values.size(); ++i) {
      EXPECT_LT(t.values[i - 1], t.values[i]) << what;
      EXPECT_NE(t.labels[i - 1], t.labels[i]) << what;
    }
    if (!r.log) {
      const double step = t.values[1] - t.values[0];
      EXPECT_TRUE(is_125(step)) << what << ": step " << step;
    }
    double previous_end = -1e300;
    for (std::size_t i = 0; i < t.values.size(); ++i) {
      const double p = t.offset_of(t.values[i], r.length);
      const double half = r.horizontal ? text_width(t.labels[i], t.font) / 2 : t.font / 2;
      EXPECT_GE(p - half, -r.before - 1e-6) << what << ": '" << t.labels[i] << "' clipped";
      EXPECT_LE(p + half, r.length + r.after + 1e-6) << what << ": '" << t.labels[i] << "' clipped";
      EXPECT_GT(p - half, previous_end) << what << ": '" << t.labels[i] << "' overlaps";
      previous_end = p + half;
    }
    if (HasFailure()) break;  // one case tells the story
  }
}

TEST(Chart, TicksOfTypicalAxes) {
  const auto values = [](const TickRequest& r) { return axis_ticks(r).labels; };
  // A 5 s run over 720 px: a tick a second.
  EXPECT_EQ(values({.lo = 0, .hi = 5, .length = 720, .before = 20, .after = 12}),
            (std::vector<std::string>{"0", "1", "2", "3", "4", "5"}));
  // The joint error of the paper job (a few 1e-5 rad at most): round values, not one "0.000";
  // the range stretched least (a step of 2e-5 would widen it 1.6 times).
  EXPECT_EQ(values({.lo = -2.3e-5, .hi = 4.1e-5, .length = 176, .horizontal = false,
                    .extend = true, .before = 6, .after = 6}),
            (std::vector<std::string>{"-3e-5", "-2e-5", "-1e-5", "0", "1e-5", "2e-5", "3e-5",
                                      "4e-5", "5e-5"}));
  // Torques saturated at ±30 with headroom.
  EXPECT_EQ(values({.lo = -33, .hi = 33, .length = 176, .horizontal = false, .extend = true,
                    .before = 6, .after = 6}),
            (std::vector<std::string>{"-40", "-20", "0", "20", "40"}));
  // A narrow window late in a run: labels relative to an offset only when they must be.
  const AxisTicks late = axis_ticks({.lo = 1000.0, .hi = 1000.001, .length = 120, .before = 20, .after = 12});
  EXPECT_GE(late.values.size(), 4u);
  EXPECT_EQ(late.note, ", relative to 1000");
  EXPECT_TRUE(axis_ticks({.lo = 5.0, .hi = 5.002, .length = 720, .before = 20}).note.empty());
  // A log axis over less than a decade still gets four ticks.
  EXPECT_GE(axis_ticks({.lo = 2, .hi = 8, .length = 400, .log = true, .before = 20, .after = 12})
                .values.size(),
            4u);
  EXPECT_EQ(values({.lo = 1e-4, .hi = 1e2, .length = 300, .horizontal = false, .log = true,
                    .extend = true, .before = 6, .after = 6}),
            (std::vector<std::string>{"1e-4", "0.001", "0.01", "0.1", "1", "10", "100"}));
}

TEST(Chart, AConstantOrSingleValueGetsAWidenedRangeWithTicksAroundIt) {
  for (const double v : {0.0, 50.0, -3e-9, 7e11}) {
    const AxisTicks t = axis_ticks({.lo = v, .hi = v, .length = 300, .horizontal = false,
                                    .extend = true, .before = 6, .after = 6});
    EXPECT_GE(t.values.size(), 4u) << v;
    EXPECT_LT(t.lo, v) << v;
    EXPECT_GT(t.hi, v) << v;
  }
}

TEST(Chart, TickLabelsHaveTheDigitsTheStepNeeds) {
  EXPECT_EQ(tick_label(0.5, 0.5), "0.5");
  EXPECT_EQ(tick_label(2.0, 1.0), "2");
  EXPECT_EQ(tick_label(0.002, 0.001), "0.002");
  EXPECT_EQ(tick_label(-40.0, 20.0), "-40");
  EXPECT_EQ(tick_label(0.0, 0.001), "0.000");
  EXPECT_EQ(tick_label(-1e-9, 0.01), "0.00");
  EXPECT_EQ(tick_label(3e12, 5e11), "3e12");
  EXPECT_EQ(tick_label(1.5e12, 5e11), "1.5e12");
  EXPECT_EQ(tick_label(-2.5e-5, 5e-6), "-2.5e-5");
}

TEST(Chart, TextWidthIsAnUpperBoundOfDejaVuAndVerdana) {
  // Advance widths in em of DejaVu Sans (and Verdana where wider): digits 0.636, '.' 0.364,
  // '-' 0.431, 'e' 0.615, 'm' 0.974, 'W' 0.989, '·' 0.318, 'N' 0.748.
  EXPECT_GE(text_width("0123456789", 10.0), 10 * 6.36);
  EXPECT_GE(text_width(".", 10.0), 3.64);
  EXPECT_GE(text_width("-", 10.0), 4.31);
  EXPECT_GE(text_width("e", 10.0), 6.15);
  EXPECT_GE(text_width("m", 10.0), 9.74);
  EXPECT_GE(text_width("W", 10.0), 9.89);
  EXPECT_GE(text_width("N·m", 10.0), 7.48 + 3.18 + 9.74);
  EXPECT_LE(text_width("0123456789", 10.0), 10 * 6.5);  // and not much more
}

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
      const double f = samples == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(samples - 1);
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
  for (int i = 0; i <= 2000; ++i) norm.points.push_back({i * 1e-3, 8.0 * std::abs(std::sin(i * 0.05))});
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
  std::size_t dots = 0;
  for (std::size_t at = svg.find("<circle"); at != std::string::npos; at = svg.find("<circle", at + 1)) ++dots;
  EXPECT_EQ(dots, 3u);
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
