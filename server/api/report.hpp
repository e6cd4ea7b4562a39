#pragma once
// GET /v1/jobs/{id}/report: one self-contained HTML page (inline CSS and SVG, no scripts).

#include <string>

#include "plots/plots.hpp"
#include "store/store.hpp"

namespace smcsim::server {

/// The report of a job with results: the software that simulated it, the metrics and bounds
/// tables (tau0 against tau0_min), the dashboard, the animation and every plot inline in a
/// grid as wide as the window (two columns printed), links to the trace as JSON and CSV, and
/// the resolved spec that reproduces it.
std::string render_report(const JobRecord& job, const Trace& trace,
                          const plots::PlotContext& context);

}  // namespace smcsim::server
