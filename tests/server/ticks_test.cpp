// The tick generator: round values, labels that fit, for any range and axis length.
#include "plots/ticks.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "ranges.hpp"

namespace smcsim::plots {
namespace {

using smcsim::testing::num_text;
using smcsim::testing::random_range;

// A step is 1, 2 or 5 times a power of ten, to 1e-6: the difference of two ticks of 3e-8
// that are 1e-14 apart keeps only about 9 digits.
bool is_125(double step) {
  const double m = step / std::pow(10.0, std::floor(std::log10(step) + 1e-6));
  return std::abs(m - 1) < 1e-6 || std::abs(m - 2) < 1e-6 || std::abs(m - 5) < 1e-6 ||
         std::abs(m - 10) < 1e-6;
}

// The property every axis of every plot relies on, over 3000 generated axes (fixed seed):
// lengths from what a 200 px panel leaves (about 110 px along x, 35 px along y) to 4000 px,
// linear and log, extended or tight. At least 4 ticks (3 on the short axes of panels under
// 150 px), increasing values covering the data range, a 1-2-5 step, distinct labels, and each
// label's extent inside the room given and clear of the next label.
TEST(Ticks, AxisTicksAreRoundReadableAndEnoughForAnyRangeAndLength) {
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
    const std::string what = std::string(r.horizontal ? "x" : "y") + (r.log ? " log" : "") + " [" +
                             num_text(r.lo) + ", " + num_text(r.hi) + "] (" +
                             num_text(r.hi - r.lo) + ") over " + std::to_string(r.length) +
                             " px, case " + std::to_string(n);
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

TEST(Ticks, TicksOfTypicalAxes) {
  const auto values = [](const TickRequest& r) { return axis_ticks(r).labels; };
  // A 5 s run over 720 px: a tick a second.
  EXPECT_EQ(values({.lo = 0, .hi = 5, .length = 720, .before = 20, .after = 12}),
            (std::vector<std::string>{"0", "1", "2", "3", "4", "5"}));
  // The joint error of the paper job (a few 1e-5 rad at most): round values, not one "0.000";
  // the range stretched least (a step of 2e-5 would widen it 1.6 times).
  EXPECT_EQ(values({.lo = -2.3e-5,
                    .hi = 4.1e-5,
                    .length = 176,
                    .horizontal = false,
                    .extend = true,
                    .before = 6,
                    .after = 6}),
            (std::vector<std::string>{"-3e-5", "-2e-5", "-1e-5", "0", "1e-5", "2e-5", "3e-5",
                                      "4e-5", "5e-5"}));
  // Torques saturated at ±30 with headroom.
  EXPECT_EQ(values({.lo = -33,
                    .hi = 33,
                    .length = 176,
                    .horizontal = false,
                    .extend = true,
                    .before = 6,
                    .after = 6}),
            (std::vector<std::string>{"-40", "-20", "0", "20", "40"}));
  // A narrow window late in a run: labels relative to an offset only when they must be.
  const AxisTicks late =
      axis_ticks({.lo = 1000.0, .hi = 1000.001, .length = 120, .before = 20, .after = 12});
  EXPECT_GE(late.values.size(), 4u);
  EXPECT_EQ(late.note, ", relative to 1000");
  EXPECT_TRUE(axis_ticks({.lo = 5.0, .hi = 5.002, .length = 720, .before = 20}).note.empty());
  // A log axis over less than a decade still gets four ticks.
  EXPECT_GE(axis_ticks({.lo = 2, .hi = 8, .length = 400, .log = true, .before = 20, .after = 12})
                .values.size(),
            4u);
  EXPECT_EQ(values({.lo = 1e-4,
                    .hi = 1e2,
                    .length = 300,
                    .horizontal = false,
                    .log = true,
                    .extend = true,
                    .before = 6,
                    .after = 6}),
            (std::vector<std::string>{"1e-4", "0.001", "0.01", "0.1", "1", "10", "100"}));
}

TEST(Ticks, AConstantOrSingleValueGetsAWidenedRangeWithTicksAroundIt) {
  for (const double v : {0.0, 50.0, -3e-9, 7e11}) {
    const AxisTicks t = axis_ticks({.lo = v,
                                    .hi = v,
                                    .length = 300,
                                    .horizontal = false,
                                    .extend = true,
                                    .before = 6,
                                    .after = 6});
    EXPECT_GE(t.values.size(), 4u) << v;
    EXPECT_LT(t.lo, v) << v;
    EXPECT_GT(t.hi, v) << v;
  }
}

TEST(Ticks, TickLabelsHaveTheDigitsTheStepNeeds) {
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

TEST(Ticks, TextWidthIsAnUpperBoundOfDejaVuAndVerdana) {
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

TEST(Ticks, ShortenedTextFitsItsRoomAndEndsWithAnEllipsis) {
  EXPECT_EQ(shortened("unit_vector", 200, 11), "unit_vector");
  const std::string cut = shortened("unit_vector boundary_layer=0.1", 100, 11);
  EXPECT_LE(text_width(cut, 11), 100.0);
  EXPECT_TRUE(cut.ends_with("…")) << cut;
  EXPECT_TRUE(cut.starts_with("unit_vec")) << cut;
  EXPECT_EQ(shortened("τ0 = 50 N·m", 30, 10).find('\xCF'), 0u);  // whole characters only
  EXPECT_EQ(shortened("abc", 1, 10), "…");
}

}  // namespace
}  // namespace smcsim::plots
