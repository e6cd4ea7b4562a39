#pragma once
// The plots of a sweep (GET /v1/sweeps/{id}/plots/{metric}.svg): a metric against one varied
// parameter, a heatmap over two, a histogram of a Monte Carlo sweep, the steps of a search.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "plots/chart.hpp"

namespace smcsim::plots {

/// One point of a sweep as the plots see it.
struct SweepPlotPoint {
  std::vector<std::optional<double>> x;  ///< per varied parameter; nullopt when not a number
  std::vector<std::string> x_text;       ///< per varied parameter, the value as JSON text
  std::optional<double> metric;          ///< nullopt when the point failed or is not done
  bool failed = false;
};

struct SweepPlotInput {
  std::string title;
  std::string mode;                           ///< grid, random or search
  std::string metric;                         ///< the metric plotted, e.g. rms_ee_error
  std::vector<std::string> parameters;        ///< JSON Pointers
  std::vector<std::string> parameter_labels;  ///< per parameter, its axis label with the unit
  std::string metric_label;                   ///< the metric's axis label with its unit
  std::vector<bool> log_scale;                ///< per parameter: the grid was log-spaced
  std::vector<SweepPlotPoint> points;         ///< in point order
  std::optional<double> tau0_min;  ///< N·m: drawn when the parameter is /controller/tau0
  std::optional<double> target;    ///< search: the metric's target
  std::optional<double> found;     ///< search: the value found
};

/// A complete SVG document. Grid with one parameter: the metric against it (log x when the
/// grid was log-spaced, failed points as dashed verticals; a categorical axis, a dot per value,
/// when the values are not numbers, e.g. controller objects); with two: a heatmap with a
/// colour bar (failed cells grey, log colour scale when `log_y`). Random: a histogram of the
/// metric. Search: the parameter value at each evaluation, marked by whether it met the target.
/// `log_y` puts the metric on a log axis. The caller checks that a grid has one or two
/// parameters.
std::string render_sweep_plot(const SweepPlotInput& input, int width, int height, bool log_y);

// ---- design studies (optimize mode) ----------------------------------------------------------

/// One evaluated design as the study plots see it.
struct StudyPlotDesign {
  std::int64_t n = 0;                       ///< point number
  std::vector<std::optional<double>> axes;  ///< the plotted values (see each plot)
  bool feasible = false;
  bool front = false;            ///< on the Pareto front (or the best design)
  std::optional<double> colour;  ///< the value the colour encodes
};

/// Best feasible objective (or hypervolume) against simulations: `points` are (simulations,
/// value), in order.
std::string render_convergence(const std::string& title, const std::string& y_label,
                               const std::vector<Point>& points, int width, int height);

/// Objective against objective: axes[0] on x, axes[1] on y; infeasible designs grey, feasible
/// ones coloured by `colour` in five bins, the front joined and ringed.
std::string render_pareto(const std::string& title, const std::string& x_label,
                          const std::string& y_label, const std::string& colour_label,
                          const std::vector<StudyPlotDesign>& designs, int width, int height);

/// Parallel coordinates: one vertical axis per name in `axes` (log-scaled where `log_axes`),
/// one polyline per design through its axes values; infeasible grey and behind, feasible
/// coloured by `colour`, the front drawn thicker on top.
std::string render_designs(const std::string& title, const std::vector<std::string>& axes,
                           const std::vector<bool>& log_axes, const std::string& colour_label,
                           const std::vector<StudyPlotDesign>& designs, int width, int height);

}  // namespace smcsim::plots
