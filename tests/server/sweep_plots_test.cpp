// The design-study plots render for ordinary and degenerate inputs: no design, one design,
// nothing feasible, every design alike, missing metrics.
#include "plots/sweep_plots.hpp"

#include <gtest/gtest.h>

#include "svg_check.hpp"

namespace smcsim::plots {
namespace {

using smcsim::testing::expect_valid_svg;

std::vector<StudyPlotDesign> designs(std::size_t n, bool feasible) {
  std::vector<StudyPlotDesign> out;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = static_cast<double>(i);
    out.push_back({static_cast<std::int64_t>(i), {10.0 + x, 0.5 / (1.0 + x), 1e-3 * x}, feasible,
                   i % 3 == 0, x});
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
    expect_valid_svg(render_designs("t", {"/controller/tau0", "/controller/c/0", "rms_ee_error"},
                                    {true, false, false}, "rms_ee_error", cases[c], 800, 500),
                     label + " designs");
  }
  expect_valid_svg(render_convergence("t", "hypervolume", {}, 800, 500), "empty convergence");
  expect_valid_svg(render_convergence("t", "best", {{16, 3.0}, {32, 2.0}, {48, 2.0}}, 200, 200),
                   "small convergence");
}

TEST(StudyPlots, TheFrontAndTheColourScaleAreDrawn) {
  const std::string svg = render_pareto("t", "x", "y", "/controller/tau0", designs(10, true), 800, 500);
  EXPECT_NE(svg.find("Pareto front"), std::string::npos);
  EXPECT_NE(svg.find("/controller/tau0 0-1.8"), std::string::npos);  // the first of five bins
  const std::string none = render_designs("t", {"a", "b", "c"}, {false, false, false}, "m",
                                          designs(4, false), 800, 500);
  EXPECT_NE(none.find("no feasible design yet"), std::string::npos);
}

}  // namespace
}  // namespace smcsim::plots
