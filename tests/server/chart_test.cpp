#include "plots/chart.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace smcsim::plots {
namespace {

// A step is 1, 2 or 5 times a power of ten.
bool is_125(double step) {
  const double m = step / std::pow(10.0, std::floor(std::log10(step) + 1e-12));
  return std::abs(m - 1) < 1e-9 || std::abs(m - 2) < 1e-9 || std::abs(m - 5) < 1e-9 ||
         std::abs(m - 10) < 1e-9;
}

TEST(Chart, TicksUseOneTwoFiveStepsAndCoverTheRange) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> exponent(-12.0, 12.0), unit(-1.0, 1.0);
  for (int n = 0; n < 2000; ++n) {
    const double scale = std::pow(10.0, exponent(rng));
    double lo = unit(rng) * scale, hi = unit(rng) * scale;
    if (lo > hi) std::swap(lo, hi);
    if (hi - lo < 1e-6 * scale) continue;
    const std::vector<double> ticks = nice_ticks(lo, hi, 10);
    ASSERT_GE(ticks.size(), 2u) << lo << " " << hi;
    EXPECT_LE(ticks.size(), 10u) << lo << " " << hi;
    const double step = ticks[1] - ticks[0];
    EXPECT_TRUE(is_125(step)) << step;
    for (std::size_t i = 1; i < ticks.size(); ++i) {
      EXPECT_NEAR(ticks[i] - ticks[i - 1], step, 1e-9 * step);
    }
    EXPECT_GE(ticks.front(), lo - 1e-9 * step);
    EXPECT_LE(ticks.back(), hi + 1e-9 * step);
    EXPECT_LT(ticks.front() - lo, step * (1 + 1e-9));  // no gap wider than a step at the ends
    EXPECT_LT(hi - ticks.back(), step * (1 + 1e-9));
  }
}

TEST(Chart, TicksOfTypicalRanges) {
  EXPECT_EQ(nice_ticks(0.0, 5.0, 10), (std::vector<double>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(nice_ticks(-50.0, 50.0, 6), (std::vector<double>{-40, -20, 0, 20, 40}));
  EXPECT_EQ(nice_ticks(-3.0, -1.0, 5), (std::vector<double>{-3, -2.5, -2, -1.5, -1}));
  const auto tiny = nice_ticks(1e-9, 5e-9, 10);
  EXPECT_NEAR(tiny[1] - tiny[0], 5e-10, 1e-18);  // 9 ticks: the finest step within 10
  const auto huge = nice_ticks(0.0, 3e12, 10);
  EXPECT_NEAR(huge[1] - huge[0], 5e11, 1.0);
}

TEST(Chart, AConstantSeriesGetsAWidenedRange) {
  const auto at_zero = nice_ticks(0.0, 0.0, 10);
  EXPECT_GE(at_zero.size(), 3u);
  EXPECT_LE(at_zero.front(), 0.0);
  EXPECT_GE(at_zero.back(), 0.0);
  const auto at_fifty = nice_ticks(50.0, 50.0, 10);
  EXPECT_LE(at_fifty.front(), 50.0);
  EXPECT_GE(at_fifty.back(), 50.0);
  EXPECT_GE(at_fifty.size(), 3u);
}

TEST(Chart, TickLabelsHaveTheDigitsTheStepNeeds) {
  EXPECT_EQ(tick_label(0.5, 0.5), "0.5");
  EXPECT_EQ(tick_label(2.0, 1.0), "2");
  EXPECT_EQ(tick_label(0.002, 0.001), "0.002");
  EXPECT_EQ(tick_label(-40.0, 20.0), "-40");
  EXPECT_EQ(tick_label(0.0, 0.001), "0.000");
  EXPECT_EQ(tick_label(3e12, 5e11), "3e+12");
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

}  // namespace
}  // namespace smcsim::plots
