// Every plot kind for every controller type, and for degenerate traces, is SVG that xmllint
// accepts and rsvg-convert renders.
#include "plots/plots.hpp"
#include "plots/chart.hpp"

#include <gtest/gtest.h>

#include "controller_params.hpp"
#include "scenarios.hpp"
#include "svg_axes.hpp"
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
  std::array<std::vector<double>, kIdealChannelCount> columns;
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
  std::array<std::vector<double>, kIdealChannelCount> columns;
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

// The scenarios the issue names: the paper job, the same with its torques saturated at
// [30, 10] N·m, and the disturbed line (whose joint 2 phase plane had one label).
std::vector<std::pair<std::string, Scenario>> issue_scenarios() {
  Scenario paper;
  Scenario limited;
  limited.torque_limit = Eigen::Vector2d(30.0, 10.0);
  return {{"paper", paper},
          {"limited", limited},
          {"line", smcsim::testing::disturbed_line(UnitVector{})}};
}

PlotContext limited_context(const Scenario& s, const Result& r) {
  PlotContext ctx = context_for(s, r);
  if (s.torque_limit) {
    ctx.torque_ref = std::array<double, 2>{(*s.torque_limit)[0], (*s.torque_limit)[1]};
    ctx.torque_ref_name = "limit";
  }
  return ctx;
}

// Every axis of every kind, at the smallest size (the dashboard's smallest: 900 x 600), the
// default, elongated ones and the largest, read back from the SVG; labels and legends off the
// data at the default size and on the dashboard. The paper job at every size, the others at
// the smallest and the default (about 2 s under ASan).
TEST(Plots, EveryAxisOfEveryKindIsReadableAtEverySize) {
  bool first = true;
  for (const auto& [name, scenario] : issue_scenarios()) {
    const Result r = simulate(scenario);
    ASSERT_EQ(r.outcome, Outcome::kSucceeded) << name;
    const PlotContext ctx = limited_context(scenario, r);
    std::vector<std::pair<int, int>> sizes{{200, 200}, {800, 500}};
    if (first) sizes.insert(sizes.end(), {{1600, 300}, {300, 1200}, {4000, 4000}});
    first = false;
    for (const std::string_view kind : kPlotKinds) {
      const bool dashboard = kind == "dashboard";
      for (auto [w, h] : sizes) {
        if (dashboard) w = std::max(w, kDashboardMinWidth), h = std::max(h, kDashboardMinHeight);
        for (const bool log : {false, true}) {
          if (log && ((kind != "errors" && kind != "sliding") || (w != 800 && w != 200))) continue;
          const std::string svg = render_plot(kind, r.trace, ctx, w, h, log);
          const std::string label = name + " " + std::string(kind) + " " + std::to_string(w) + "x" +
                                    std::to_string(h) + (log ? " log" : "");
          smcsim::testing::expect_readable_axes(svg, w, h, label);
          if (w == 800 || dashboard) smcsim::testing::expect_clear_annotations(svg, label);
        }
      }
    }
  }
}

TEST(Plots, TorqueReferenceLinesCarryTheirValues) {
  Scenario limited;
  limited.torque_limit = Eigen::Vector2d(30.0, 10.0);
  const Result r = simulate(limited);
  const std::string svg = render_plot("torques", r.trace, limited_context(limited, r),
                                      kDefaultWidth, kDefaultHeight, false);
  for (const char* label :
       {"+limit = 30 N·m", "-limit = -30 N·m", "+limit = 10 N·m", "-limit = -10 N·m"}) {
    EXPECT_NE(svg.find(label), std::string::npos) << label;
  }
}

// The ideal law's tau2 band would cover tau1's in one panel: the dashboard gives each its own.
TEST(Plots, TheDashboardDrawsEachJointsTorqueInItsOwnPanel) {
  Scenario s;
  const Result r = simulate(s);
  const std::string svg = render_plot("dashboard", r.trace, context_for(s, r), kDashboardWidth,
                                      kDashboardHeight, false);
  ASSERT_EQ(smcsim::testing::parse_charts(svg).size(), 7u);  // six panels, torques split in two
  const std::size_t tau1 = smcsim::testing::occurrences(svg, ">tau1 (N·m)<");
  const std::size_t tau2 = smcsim::testing::occurrences(svg, ">tau2 (N·m)<");
  EXPECT_EQ(tau1, 1u);
  EXPECT_EQ(tau2, 1u);
}

TEST(Plots, AWindowShowsOnlyItsSamples) {
  Scenario s;
  const Result r = simulate(s);
  const PlotContext ctx = context_for(s, r);
  const TimeWindow window{2.0, 2.02};  // 20 control periods: the switching itself
  for (const std::string_view kind : kPlotKinds) {
    const bool dashboard = kind == "dashboard";
    const int w = dashboard ? kDashboardWidth : kDefaultWidth;
    const int h = dashboard ? kDashboardHeight : kDefaultHeight;
    const std::string svg = render_plot(kind, r.trace, ctx, w, h, false, window);
    smcsim::testing::expect_readable_axes(svg, w, h, std::string(kind) + " window");
    if (kind == "torques" || kind == "joints" || kind == "sliding") {
      for (const auto& c : smcsim::testing::parse_charts(svg)) {
        for (const auto& t : c.x_ticks) {
          double v = 0.0;
          ASSERT_TRUE(smcsim::testing::label_value(t.text, v)) << t.text;
          EXPECT_GE(v, 2.0 - 1e-9) << kind;
          EXPECT_LE(v, 2.02 + 1e-9) << kind;
        }
      }
    }
  }
  // A window without samples says so.
  const std::string none = render_plot("torques", r.trace, ctx, 800, 500, false, {20.0, 30.0});
  EXPECT_NE(none.find("no samples in [20, 30] s"), std::string::npos);
  smcsim::testing::expect_valid_svg(none, "empty window");
}

TEST(Plots, CompareTorquesDrawsTheJointAskedForOrBoth) {
  Scenario ideal, layer;
  layer.controller = UnitVector{{10.0, 10.0}, 50.0, 0.1};
  const Result a = simulate(ideal), b = simulate(layer);
  std::vector<CompareItem> items{{&a.trace, context_for(ideal, a)},
                                 {&b.trace, context_for(layer, b)}};
  items[0].context.title = "ideal";
  items[1].context.title = "phi 0.1";
  const std::string both = render_compare("torques", items, 800, 500);
  EXPECT_EQ(smcsim::testing::parse_charts(both).size(), 2u);
  smcsim::testing::expect_readable_axes(both, 800, 500, "compare both");
  const std::string second = render_compare("torques", items, 800, 500, 2);
  ASSERT_EQ(smcsim::testing::parse_charts(second).size(), 1u);
  EXPECT_NE(second.find("Torque, joint 2"), std::string::npos);
  EXPECT_EQ(second.find("Torque, joint 1"), std::string::npos);
  // The ideal law's band is drawn first and translucent, the smooth torque over it.
  const std::size_t band = both.find("stroke-opacity=\"0.6\"");
  ASSERT_NE(band, std::string::npos);
  EXPECT_NE(both.find("stroke=\"" + std::string(kPalette[1]) + "\"", band), std::string::npos);
}

}  // namespace
}  // namespace smcsim::plots
