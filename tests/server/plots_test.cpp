// Every plot kind for every controller type, and for degenerate traces, is SVG that xmllint
// accepts and rsvg-convert renders.
#include "plots/plots.hpp"

#include <gtest/gtest.h>

#include "controller_params.hpp"
#include "svg_check.hpp"
#include "temp_dir.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "smcsim/simulator.hpp"

namespace smcsim::plots {
namespace {

using smcsim::testing::expect_valid_svg;

PlotContext context_for(const Scenario& s, const Result& r) {
  PlotContext ctx;
  ctx.title = "test <job> & \"quotes\"";
  ctx.l1 = s.robot.l1;
  ctx.l2 = s.robot.l2;
  const Eigen::Vector2d c = sliding_gains(s.controller);
  ctx.c = std::array<double, 2>{c[0], c[1]};
  ctx.torque_ref = std::array<double, 2>{50.0, 50.0};
  ctx.reaching_time = r.metrics.reaching_time;
  ctx.key_metrics = {"rms tip error 1.2 mm"};
  return ctx;
}

class PlotsForController : public ::testing::TestWithParam<Controller> {};

TEST_P(PlotsForController, EveryKindIsValidSvg) {
  Scenario s;
  s.controller = GetParam();
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  for (const std::string_view kind : kPlotKinds) {
    for (const bool log : {false, true}) {
      const std::string svg =
          render_plot(kind, r.trace, context_for(s, r), kDefaultWidth, kDefaultHeight, log);
      EXPECT_NE(svg.find("<title>"), std::string::npos);
      expect_valid_svg(svg, std::string(kind) + (log ? " log" : ""));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Controllers, PlotsForController, testing::kAllControllers,
                         testing::controller_name);

TEST(Plots, DivergedConstantAndEmptyTracesStillRender) {
  Scenario wild;
  wild.controller = ComputedTorque{{1e9, 1e9}, {1e5, 1e5}};  // unstable at Ts = 1 ms
  const Result diverged = simulate(wild);
  ASSERT_EQ(diverged.outcome, Outcome::kDiverged);
  std::array<std::vector<double>, kChannelCount> columns;
  for (auto& column : columns) column.assign(50, 0.25);
  const Trace constant = Trace::from_columns(columns);
  const Trace empty;
  for (const Trace* trace : std::vector<const Trace*>{&diverged.trace, &constant, &empty}) {
    for (const std::string_view kind : kPlotKinds) {
      expect_valid_svg(render_plot(kind, *trace, PlotContext{}, 640, 400, kind == "errors"),
                       std::string(kind));
    }
  }
}

TEST(Plots, SpectrumMarksTheCutoffAndTheChatteringFrequency) {
  Scenario s;  // the paper's ideal law: its torque switches every period, near 500 Hz
  const Result r = simulate(s);
  ASSERT_TRUE(r.metrics.chattering_frequency.has_value());
  PlotContext ctx = context_for(s, r);
  ctx.chattering_cutoff = 12.5;
  ctx.chattering_frequency = r.metrics.chattering_frequency;
  const std::string svg =
      render_plot("spectrum", r.trace, ctx, kDefaultWidth, kDefaultHeight, false);
  expect_valid_svg(svg, "paper spectrum");
  EXPECT_NE(svg.find("cutoff 12.5 Hz"), std::string::npos);
  EXPECT_NE(svg.find("chattering_frequency"), std::string::npos);
  EXPECT_NE(svg.find("PSD"), std::string::npos);

  // Zero torque (nothing to take a logarithm of) and a single sample (no spectrum at all).
  std::array<std::vector<double>, kChannelCount> columns;
  for (auto& column : columns) column.assign(5001, 0.0);
  for (std::size_t k = 0; k < 5001; ++k) {
    columns[static_cast<std::size_t>(Channel::kT)][k] = 1e-3 * static_cast<double>(k);
  }
  const Trace still = Trace::from_columns(columns);
  for (auto& column : columns) column.assign(1, 0.5);
  const Trace one = Trace::from_columns(columns);
  for (const Trace* trace : {&still, &one}) {
    const Metrics m = compute_metrics(*trace, {});
    EXPECT_FALSE(m.chattering_frequency.has_value());
    PlotContext plain;
    plain.chattering_frequency = m.chattering_frequency;
    const std::string out = render_plot("spectrum", *trace, plain, 640, 400, false);
    expect_valid_svg(out, trace->size() == 1 ? "1-sample spectrum" : "zero-torque spectrum");
    EXPECT_NE(out.find("cutoff 10 Hz"), std::string::npos);
  }
}

TEST(Plots, AMillionSampleJobStaysUnder400KilobytesPerPlot) {
  Scenario s;
  s.simulation.duration = 999.999;  // 999999 periods: the 1e6-sample limit, t = 0 included
  s.simulation.substeps = 1;
  s.trajectory = Circle{.period = 999.999};
  const Result r = simulate(s);
  ASSERT_EQ(r.trace.size(), 1'000'000u);
  for (const std::string_view kind : kPlotKinds) {
    const bool dashboard = kind == "dashboard";
    const std::string svg =
        render_plot(kind, r.trace, context_for(s, r), dashboard ? kDashboardWidth : kDefaultWidth,
                    dashboard ? kDashboardHeight : kDefaultHeight, false);
    EXPECT_LT(svg.size(), 400'000u) << kind;
    if (dashboard) expect_valid_svg(svg, "1e6 dashboard");
  }
}

TEST(Plots, CompareOverlaysOneToEightJobs) {
  std::vector<Result> results;
  std::vector<Scenario> scenarios;
  for (int i = 0; i < 8; ++i) {
    Scenario s;
    s.controller = UnitVector{{10.0, 10.0}, 30.0 + 10.0 * i, 0.02 * i};
    scenarios.push_back(s);
    results.push_back(simulate(s));
  }
  for (const std::size_t n : {std::size_t{1}, std::size_t{8}}) {
    std::vector<CompareItem> items;
    for (std::size_t i = 0; i < n; ++i) {
      PlotContext ctx = context_for(scenarios[i], results[i]);
      ctx.title = "tau0 " + std::to_string(30 + 10 * i);
      items.push_back({&results[i].trace, ctx});
    }
    for (const std::string_view kind : kCompareKinds) {
      const std::string svg = render_compare(kind, items, kDefaultWidth, kDefaultHeight);
      expect_valid_svg(svg, std::string(kind) + " x" + std::to_string(n));
      EXPECT_NE(svg.find(items.back().context.title), std::string::npos) << "legend entry";
    }
  }
}

}  // namespace
}  // namespace smcsim::plots
