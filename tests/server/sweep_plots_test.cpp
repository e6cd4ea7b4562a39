// The sweep plots: every axis readable (round ticks that fit), a categorical axis for values
// that are not numbers, units on the axes. The design-study plots render for ordinary and
// degenerate inputs: no design, one design, nothing feasible, every design alike, missing
// metrics.
#include "plots/sweep_plots.hpp"

#include <gtest/gtest.h>

#include "svg_axes.hpp"
#include "svg_check.hpp"

namespace smcsim::plots {
namespace {

using smcsim::testing::expect_valid_svg;

using smcsim::testing::expect_readable_axes;
using smcsim::testing::parse_charts;

SweepPlotPoint point(std::optional<double> x, const std::string& text, std::optional<double> m,
                     bool failed = false) {
  return {{x}, {text}, m, failed};
}

// An input of rms_ee_error over `parameters` (labelled `labels`), no points yet.
SweepPlotInput input(const std::string& mode, std::vector<std::string> parameters,
                     std::vector<std::string> labels) {
  SweepPlotInput in;
  in.title = "sweep: rms_ee_error";
  in.mode = mode;
  in.metric = "rms_ee_error";
  in.metric_label = "rms_ee_error (m)";
  in.log_scale.assign(parameters.size(), false);
  in.parameters = std::move(parameters);
  in.parameter_labels = std::move(labels);
  return in;
}

SweepPlotInput one_parameter(const std::string& mode) {
  SweepPlotInput in = input(mode, {"/controller/tau0"}, {"tau0 (N·m)"});
  in.log_scale = {mode == "grid"};
  for (int i = 0; i < 41; ++i) {
    const double tau0 = 5.0 * std::pow(100.0, i / 40.0);
    in.points.push_back(point(tau0, std::to_string(tau0),
                              i == 3 ? std::nullopt : std::optional(1e-3 * (1 + std::abs(i - 20))),
                              i == 3));
  }
  in.tau0_min = 137.5;
  in.target = 0.005;
  in.found = 41.9;
  return in;
}

TEST(SweepPlots, EveryAxisIsReadableAndLabelledWithItsUnit) {
  SweepPlotInput heat = input("grid", {"/controller/tau0", "/controller/boundary_layer"},
                              {"tau0 (N·m)", "phi (rad/s)"});
  for (int i = 0; i < 30; ++i) {
    for (int j = 0; j < 12; ++j) {
      heat.points.push_back({{10.0 + 10 * i, 0.01 * j},
                             {std::to_string(10 + 10 * i), "0.0" + std::to_string(j)},
                             1e-3 * (1 + i + j),
                             false});
    }
  }
  for (const auto& [in, name] :
       {std::pair{one_parameter("grid"), "grid"}, std::pair{one_parameter("random"), "random"},
        std::pair{one_parameter("search"), "search"}, std::pair{heat, "heatmap"}}) {
    for (const auto& [w, h] : {std::pair{800, 500}, std::pair{200, 200}, std::pair{1600, 300}}) {
      for (const bool log : {false, true}) {
        const std::string svg = render_sweep_plot(in, w, h, log);
        const std::string label = std::string(name) + " " + std::to_string(w) + "x" +
                                  std::to_string(h) + (log ? " log" : "");
        expect_readable_axes(svg, w, h, label);
        if (w == 800 && !log) expect_valid_svg(svg, label);
        EXPECT_EQ(svg.find(">/controller/tau0<"), std::string::npos) << label << ": raw pointer";
        EXPECT_NE(svg.find("rms_ee_error (m)"), std::string::npos) << label;
        if (in.mode != "random") {
          EXPECT_NE(svg.find("tau0 (N·m)"), std::string::npos) << label;
        }
      }
    }
  }
}

TEST(SweepPlots, AGridOverControllerObjectsHasACategoricalAxis) {
  SweepPlotInput in = input("grid", {"/controller"}, {"controller"});
  in.points = {point(std::nullopt, "unit_vector", 1.2e-3),
               point(std::nullopt, "super_twisting", 0.8e-3),
               point(std::nullopt, "computed_torque", std::nullopt, true)};
  const std::string svg = render_sweep_plot(in, 800, 500, false);
  const auto charts = parse_charts(svg);
  ASSERT_EQ(charts.size(), 1u);
  EXPECT_TRUE(charts[0].categorical_x);
  ASSERT_EQ(charts[0].x_ticks.size(), 3u);
  EXPECT_EQ(charts[0].x_ticks[2].text, "computed_torque");
  EXPECT_EQ(smcsim::testing::occurrences(svg, "<circle"), 3u);  // two results and the failed point
  EXPECT_NE(svg.find("(1 failed)"), std::string::npos);
  expect_readable_axes(svg, 800, 500, "laws");
}

std::vector<StudyPlotDesign> designs(std::size_t n, bool feasible) {
  std::vector<StudyPlotDesign> out;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = static_cast<double>(i);
    out.push_back({static_cast<std::int64_t>(i),
                   {10.0 + x, 0.5 / (1.0 + x), 1e-3 * x},
                   feasible,
                   i % 3 == 0,
                   x});
  }
  return out;
}

TEST(StudyPlots, RenderForOrdinaryAndDegenerateStudies) {
  std::vector<std::vector<StudyPlotDesign>> cases = {designs(0, true), designs(1, true),
                                                     designs(40, true), designs(40, false)};
  std::vector<StudyPlotDesign> alike = designs(5, true);
  for (StudyPlotDesign& d : alike) d.axes = {1.0, 1.0, 1.0};
  cases.push_back(alike);
  std::vector<StudyPlotDesign> missing = designs(6, true);
  missing[2].axes = {std::nullopt, 0.1, std::nullopt};
  missing[3].colour.reset();
  cases.push_back(missing);
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const std::string label = "case " + std::to_string(c);
    expect_valid_svg(render_pareto("t <&>", "torque_variation", "rms_ee_error", "/controller/tau0",
                                   cases[c], 800, 500),
                     label + " pareto");
    const std::string parallel =
        render_designs("t", {"tau0 (N·m)", "c, joint 1 (1/s)", "rms_ee_error (m)"},
                       {true, false, false}, "rms_ee_error", cases[c], 800, 500);
    expect_valid_svg(parallel, label + " designs");
    expect_readable_axes(parallel, 800, 500, label + " designs");
    expect_readable_axes(render_pareto("t", "torque_variation (N·m/s)", "rms_ee_error (m)",
                                       "tau0 (N·m)", cases[c], 800, 500),
                         800, 500, label + " pareto");
  }
  expect_valid_svg(render_convergence("t", "hypervolume", {}, 800, 500), "empty convergence");
  expect_valid_svg(render_convergence("t", "best", {{16, 3.0}, {32, 2.0}, {48, 2.0}}, 200, 200),
                   "small convergence");
}

TEST(StudyPlots, TheFrontAndTheColourScaleAreDrawn) {
  const std::string svg =
      render_pareto("t", "x", "y", "/controller/tau0", designs(10, true), 800, 500);
  EXPECT_NE(svg.find("Pareto front"), std::string::npos);
  EXPECT_NE(svg.find("/controller/tau0 0-1.8"), std::string::npos);  // the first of five bins
  const std::string none =
      render_designs("t", {"a", "b", "c"}, {false, false, false}, "m", designs(4, false), 800, 500);
  EXPECT_NE(none.find("no feasible design yet"), std::string::npos);
}

}  // namespace
}  // namespace smcsim::plots
