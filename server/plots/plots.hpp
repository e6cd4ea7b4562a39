#pragma once
// The plots of one job's trace (GET /v1/jobs/{id}/plots/{kind}.svg) and comparisons of jobs.

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "smcsim/trace.hpp"

namespace smcsim::plots {

inline constexpr std::array<std::string_view, 8> kPlotKinds = {
    "workspace", "joints", "errors", "torques", "sliding", "phase", "spectrum", "dashboard"};
/// The kinds that have a log form (`scale=log`): |e|, ||s|| and the dashboard's panels of them.
inline constexpr std::array<std::string_view, 3> kLogScaleKinds = {"errors", "sliding",
                                                                    "dashboard"};
inline constexpr std::array<std::string_view, 4> kCompareKinds = {"workspace", "torques", "errors",
                                                                  "sliding"};

/// What a plot needs besides the trace, taken from the job's resolved spec and metrics.
struct PlotContext {
  std::string title;                                ///< job name, or its id
  double l1 = 1.0;                                  ///< m, for the workspace boundary
  double l2 = 1.0;                                  ///< m
  std::optional<std::array<double, 2>> c;           ///< sliding-line slopes (phase plot)
  std::optional<std::array<double, 2>> torque_ref;  ///< ±tau0 per joint or the torque limit
  std::string torque_ref_name = "tau0";             ///< reference lines are labelled ±name
  double reach_threshold = 0.1;                     ///< rad/s
  std::optional<double> reaching_time;  ///< s, the metric: within the threshold from then on
  double chattering_cutoff = 10.0;                  ///< Hz, marked on the spectrum
  std::optional<double> chattering_frequency;       ///< Hz, the metric, marked on the spectrum
  /// Hz per joint, the describing-function prediction (chattering.hpp), marked beside it
  std::array<std::optional<double>, 2> predicted_frequency;
  std::vector<std::string> key_metrics;             ///< "rms_ee_error = 1.19 mm", for the dashboard
};

/// Default and bounds of ?width=&height=, px. The dashboard's six panels need at least
/// kDashboardMinWidth x kDashboardMinHeight (each panel 300 x 272 px, the torque panel split
/// in two).
inline constexpr int kDefaultWidth = 800;
inline constexpr int kDefaultHeight = 500;
inline constexpr int kDashboardWidth = 1200;
inline constexpr int kDashboardHeight = 820;
inline constexpr int kMinSize = 200;
inline constexpr int kDashboardMinWidth = 900;
inline constexpr int kDashboardMinHeight = 600;
inline constexpr int kMaxSize = 4000;

/// The part of a trace a plot shows: the samples with t0 <= t <= t1 (s); an unset end is the
/// trace's own.
struct TimeWindow {
  std::optional<double> t0;
  std::optional<double> t1;
};

/// A complete SVG document; `kind` must be one of kPlotKinds. `log_scale` draws |e| (errors)
/// and ||s|| (sliding) on a log axis. Every kind shows the samples of `window` only (the
/// spectrum is that of the window).
std::string render_plot(std::string_view kind, const Trace& trace, const PlotContext& context,
                        int width, int height, bool log_scale, const TimeWindow& window = {});

/// Overlay of several jobs (up to 8) for one of kCompareKinds, legend by job title. Torques:
/// `joint` 1 or 2 draws that joint, 0 both (two panels).
struct CompareItem {
  const Trace* trace;
  PlotContext context;
};
std::string render_compare(std::string_view kind, const std::vector<CompareItem>& items, int width,
                           int height, int joint = 0, const TimeWindow& window = {});

}  // namespace smcsim::plots
