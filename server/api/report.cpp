#include "api/report.hpp"

#include <cstdio>

#include <nlohmann/json.hpp>

#include "jobs/units.hpp"
#include "plots/animation.hpp"
#include "plots/chart.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;
using plots::xml_escape;

// A row of a table: the key in the job's metrics or bounds and what it means; the unit comes
// from jobs/units.hpp.
struct Quantity {
  const char* key;
  const char* label;
};

constexpr Quantity kMetrics[] = {
    {"rms_ee_error", "RMS tip error"},
    {"max_ee_error", "max tip error"},
    {"final_ee_error", "final tip error"},
    {"rms_joint_error", "RMS joint error"},
    {"max_joint_error", "max joint error"},
    {"reaching_time", "reaching time (||s|| <= threshold from then to the end; — if never)"},
    {"first_reach_time", "first time ||s|| <= threshold"},
    {"on_manifold_fraction", "fraction of the run with ||s|| <= threshold"},
    {"max_abs_tau", "max |tau_i|"},
    {"control_energy", "control energy Σ||tau||² Ts"},
    {"torque_variation", "torque variation (chattering index)"},
    {"rms_torque_rate", "RMS torque rate ||Δtau|| / Ts"},
    {"chattering_power", "torque power above the cutoff (fraction)"},
    {"chattering_frequency", "strongest torque frequency above the cutoff"},
    {"switching_rate", "sign changes of s1 and s2 per second"},
    {"torque_variation_cmd", "torque variation of the command"},
    {"rms_torque_rate_cmd", "RMS rate of the command"},
    {"chattering_power_cmd", "command power above the cutoff (fraction)"},
    {"chattering_frequency_cmd", "strongest command frequency above the cutoff"},
};

constexpr Quantity kBounds[] = {
    {"m_plus", "M+ = max λmax(M)"},
    {"m_minus", "M- = min λmin(M)"},
    {"n_plus", "N+ = max ||N(q_d, q_d')||"},
    {"a_plus", "A+ = max ||q_d''||"},
    {"v_plus", "max ||q_d'||"},
    {"xi", "margin ξ"},
    {"tau0_min", "sufficient tau0 = M+ (N+/M- + A+) + ξ"},
};

std::string number(const json& v) {
  if (!v.is_number()) return "—";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", v.get<double>());
  return buffer;
}

std::string table(const json& values, std::span<const Quantity> rows,
                  std::span<const units::Unit> unit_table) {
  std::string out =
      "<table>\n<thead><tr><th>quantity</th><th>value</th><th>unit</th></tr></thead><tbody>\n";
  for (const Quantity& q : rows) {
    const std::optional<units::Unit> unit = units::find(unit_table, q.key);
    out += "<tr><td>" + xml_escape(q.label) + " <code>" + q.key + "</code></td><td class=\"num\">" +
           number(values.is_object() ? values.value(q.key, json()) : json()) + "</td><td>" +
           std::string(unit ? unit->unit : "") + "</td></tr>\n";
  }
  return out + "</tbody></table>\n";
}

// Inline SVGs share one HTML id space: give every clip path of a plot a prefix of its own.
std::string inline_svg(std::string svg, const std::string& prefix) {
  svg.erase(0, svg.find("<svg"));
  for (const std::string from : {"id=\"clip", "url(#clip"}) {
    const std::string to = from.substr(0, from.size() - 4) + prefix + "clip";
    for (auto at = svg.find(from); at != std::string::npos; at = svg.find(from, at + to.size())) {
      svg.replace(at, from.size(), to);
    }
  }
  return svg;
}

// The page uses the window's width: the plots flow in a grid of as many columns as fit (one on a
// phone), the dashboard spans the grid. Printed (Chromium's print to PDF), two columns on A4 and
// no figure split across pages: the whole report in a few pages.
constexpr const char* kStyle = R"css(
body { font-family: "DejaVu Sans", Verdana, Arial, sans-serif; color: #222; margin: 1.5em;
       line-height: 1.4; }
h1 { font-size: 1.6em; margin: 0 0 0.2em; }
h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.4em; }
.meta { color: #555; margin: 0.2em 0; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #ddd; padding: 0.2em 0.6em; text-align: left; }
th { background: #f3f3f3; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.tables { display: flex; flex-wrap: wrap; gap: 0 2em; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(min(100%, 460px), 1fr));
        gap: 1em; align-items: start; }
.wide { grid-column: 1 / -1; }
figure { margin: 0; break-inside: avoid; }
figure svg { display: block; width: 100%; height: auto; border: 1px solid #eee; }
figure.animation svg { max-width: 640px; margin: 0 auto; }
figcaption { color: #555; font-size: 0.9em; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
.verdict { font-weight: bold; }
@page { size: A4; margin: 12mm; }
@media print {
  body { margin: 0; font-size: 9pt; }
  h2 { margin-top: 0.8em; break-after: avoid; }
  .grid { grid-template-columns: 1fr 1fr; gap: 0.6em; }
  figure.animation svg { max-width: 100%; }
  pre { white-space: pre-wrap; font-size: 7pt; overflow: visible; column-count: 3; }
  a { color: inherit; text-decoration: none; }
  .tables section, table { break-inside: avoid; }
}
)css";

std::string figure(const std::string& id, const std::string& cls, const std::string& svg,
                   const std::string& caption) {
  return "<figure id=\"" + id + "\"" + (cls.empty() ? "" : " class=\"" + cls + "\"") + ">\n" + svg +
         "<figcaption>" + caption + "</figcaption>\n</figure>\n";
}

std::string link(const std::string& href, const std::string& text) {
  return "<a href=\"" + href + "\">" + text + "</a>";
}

}  // namespace

std::string render_report(const JobRecord& job, const Trace& trace,
                          const plots::PlotContext& context) {
  const json spec = json::parse(job.spec);
  const json metrics = job.metrics ? json::parse(*job.metrics) : json();
  const json bounds = job.bounds ? json::parse(*job.bounds) : json();
  const std::string self = "/v1/jobs/" + job.id;

  std::string out = "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  out += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  out += "<title>smcsim report: " + xml_escape(context.title) + "</title>\n";
  out += std::string("<style>") + kStyle + "</style>\n</head>\n<body>\n";
  out += "<h1>" + xml_escape(context.title) + "</h1>\n";
  out += "<p class=\"meta\">job <code>" + job.id + "</code> · " + job.status + " · created " +
         job.created_at + " · finished " + job.finished_at.value_or("—") + " · " +
         std::to_string(job.samples) + " samples</p>\n";
  // What produced these numbers: with the spec below, all it takes to reproduce them.
  out += "<p class=\"meta\" id=\"software\">simulated by smcsim " +
         xml_escape(job.software.value_or("(unknown version)")) + ", commit <code>" +
         xml_escape(job.software_commit.value_or("unknown")) + "</code></p>\n";

  // The paper's question: how conservative is the sufficient tau0?
  const json& controller = spec["controller"];
  if (controller.contains("tau0") && bounds.is_object()) {
    const double tau0_min = bounds["tau0_min"].get<double>();
    const double tau0 = controller["tau0"].is_array() ? controller["tau0"][0].get<double>()
                                                      : controller["tau0"].get<double>();
    char line[256];
    std::snprintf(line, sizeof line,
                  "tau0 = %.6g N·m against the sufficient tau0_min = %.6g N·m (ratio %.3g): %s",
                  tau0, tau0_min, tau0 / tau0_min,
                  tau0 >= tau0_min ? "the reaching condition is guaranteed"
                                   : "below the sufficient value; the simulation shows whether it "
                                     "tracks anyway");
    out += "<p class=\"verdict\">" + xml_escape(line) + "</p>\n";
    if (bounds.contains("assumes") && bounds["assumes"].is_string()) {
      out += "<p class=\"meta\">" + xml_escape(bounds["assumes"].get<std::string>()) + "</p>\n";
    }
  }
  // What the describing function expects of a relay on a slow drive, before any simulation.
  if (context.predicted_frequency[0] || context.predicted_frequency[1]) {
    std::string line = "chattering predicted (describing function):";
    for (std::size_t j = 0; j < 2; ++j) {
      if (context.predicted_frequency[j]) {
        char text[96];
        std::snprintf(text, sizeof text, " joint %zu at %.4g Hz;", j + 1,
                      *context.predicted_frequency[j]);
        line += text;
      }
    }
    char measured[96];
    if (metrics.is_object() && metrics.value("chattering_frequency", json()).is_number()) {
      std::snprintf(measured, sizeof measured, " simulated %.4g Hz",
                    metrics["chattering_frequency"].get<double>());
      line += measured;
    }
    out += "<p class=\"meta\" id=\"prediction\">" + xml_escape(line) + "</p>\n";
  }

  out += "<div class=\"tables\">\n<section>\n<h2>Metrics</h2>\n" +
         table(metrics, kMetrics, units::kMetrics) + "</section>\n<section>\n<h2>Bounds</h2>\n" +
         table(bounds, kBounds, units::kBounds) + "</section>\n</div>\n";

  out += "<h2>Plots</h2>\n<div class=\"grid\">\n";
  out += figure("plot-dashboard", "wide",
                inline_svg(plots::render_plot("dashboard", trace, context, plots::kDashboardWidth,
                                              plots::kDashboardHeight, false),
                           "dashboard-"),
                link(self + "/plots/dashboard.svg", "dashboard.svg"));
  out += figure("plot-animation", "animation",
                inline_svg(plots::render_animation(trace, context, plots::kAnimationWidth,
                                                   plots::kAnimationHeight, 1.0, "anim-"),
                           "anim-"),
                link(self + "/plots/animation.svg", "animation.svg") +
                    " (real time; ?speed= for another pace)");
  for (const std::string_view kind : plots::kPlotKinds) {
    if (kind == "dashboard") continue;
    const std::string k(kind);
    out += figure("plot-" + k, "",
                  inline_svg(plots::render_plot(kind, trace, context, plots::kDefaultWidth,
                                                plots::kDefaultHeight, false),
                             k + "-"),
                  link(self + "/plots/" + k + ".svg", k + ".svg"));
  }
  out += "</div>\n";

  out += "<h2>Trace</h2>\n<p>" + link(self + "/trace", "JSON") + " · " +
         link(self + "/trace?format=csv", "CSV") + " (" + std::to_string(job.samples) +
         " samples, " + std::to_string(trace.channel_count()) + " channels)</p>\n";
  out +=
      "<h2>Resolved specification</h2>\n<p>Every field, defaults filled in: POST it to "
      "<code>/v1/jobs</code> on the same version to run the job again (the core is "
      "deterministic on one build).</p>\n<pre id=\"spec\">" +
      xml_escape(spec.dump(2)) + "</pre>\n";
  out += "</body>\n</html>\n";
  return out;
}

}  // namespace smcsim::server
