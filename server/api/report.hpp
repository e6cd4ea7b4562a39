#pragma once
// GET /v1/jobs/{id}/report: one self-contained HTML page (inline CSS and SVG, no scripts).

#include <string>

#include "plots/plots.hpp"
#include "store/job_store.hpp"

namespace smcsim::server {

/// The report of a succeeded job: resolved spec, metrics and bounds tables (tau0 against
/// tau0_min), every plot inline, links to the trace as JSON and CSV.
std::string render_report(const JobRecord& job, const Trace& trace,
                          const plots::PlotContext& context);

}  // namespace smcsim::server
