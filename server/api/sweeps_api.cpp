#include "api/sweeps_api.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <span>

#include <nlohmann/json.hpp>

#include "api/api_common.hpp"
#include "api/live.hpp"
#include "api/problem.hpp"
#include "api/resimulation_cache.hpp"
#include "api/router.hpp"
#include "api/trace_source.hpp"
#include "jobs/bounds_cache.hpp"
#include "jobs/change_feed.hpp"
#include "jobs/job_runner.hpp"
#include "jobs/job_spec.hpp"
#include "jobs/units.hpp"
#include "log.hpp"
#include "plots/sweep_plots.hpp"
#include "smcsim/bounds.hpp"
#include "store/store.hpp"
#include "sweeps/study.hpp"
#include "sweeps/sweep_spec.hpp"

namespace smcsim::server {
namespace {

using units::field_label;
using units::metric_label;

// The parameters of a metric's plot, a sweep's or a study's ({metric}.svg).
const std::vector<std::string> kMetricPlotQuery = {"width", "height", "scale"};

using nlohmann::json;
using nlohmann::ordered_json;

// A varied value as an axis label: numbers short, strings bare, a controller object by its type
// and the fields given ("super_twisting k1=[30,10]").
std::string value_label(const json& v) {
  if (v.is_number()) return short_number(v.get<double>());
  if (v.is_string()) return v.get<std::string>();
  if (v.is_array()) {
    std::string out;
    for (const json& e : v) out += (out.empty() ? "" : ",") + value_label(e);
    return "[" + out + "]";
  }
  if (v.is_object()) {
    std::string out = v.contains("type") ? value_label(v["type"]) : "";
    for (const auto& [key, value] : v.items()) {
      if (key != "type") out += (out.empty() ? "" : " ") + key + "=" + value_label(value);
    }
    return out.empty() ? "{}" : out;
  }
  return v.dump();
}

// A parameter (a JSON Pointer) or a metric, with its unit.
std::string axis_label(const std::string& key) {
  return key.starts_with("/") ? field_label(key) : metric_label(key);
}

SweepRecord find_sweep(Services& s, const std::string& id) {
  if (!valid_job_id(id)) {
    throw ApiError(404, "", "no sweep with id '" + id + "' (ids are 32 hexadecimal digits)");
  }
  std::optional<SweepRecord> r = s.store.find_sweep(id);
  if (!r) throw ApiError(404, "", "no sweep with id '" + id + "'");
  return *r;
}

bool active(const SweepRecord& r) {
  return r.status == kQueued || r.status == kRunning;
}

SweepSpec spec_of(const SweepRecord& r) {
  return parse_sweep_spec_text(r.spec, false);
}

std::optional<Bounds> base_bounds(Services& s, const SweepSpec& spec) {
  try {
    const JobSpec base = parse_job_spec(spec.base);
    return s.bounds.get(base.scenario.robot, base.scenario.trajectory);
  } catch (const std::exception&) {
    return std::nullopt;  // a base whose bounds cannot be computed still runs
  }
}

std::string metric_param(const Request& request, const char* name) {
  const std::string value = request.query_param(name).value_or("");
  if (is_metric(value)) return value;
  throw ApiError(
      400, "",
      std::string(name) + " must be a metric name (" + metric_list() + "), got '" + value + "'",
      {{std::string("/") + name, "unknown metric '" + value + "'"}});
}

std::optional<double> metric_of(const PointRecord& p, const std::string& metric) {
  if (p.status != kSucceeded || !p.metrics) return std::nullopt;
  const json m = json::parse(*p.metrics);
  const auto it = m.find(metric);
  if (it == m.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

json values_object(const SweepSpec& spec, const std::string& values_text) {
  const json values = json::parse(values_text);
  json out = json::object();
  for (std::size_t i = 0; i < spec.parameters.size() && i < values.size(); ++i) {
    out[spec.parameters[i].pointer] = values[i];
  }
  return out;
}

// The unit of every metric and of every varied parameter (by its pointer; "" for a choice or
// a pure number): the sweep's and its points' `units`.
json sweep_units(const SweepSpec& spec) {
  json out = units_json();
  for (const SweepParameter& p : spec.parameters) out[p.pointer] = units::field_unit(p.pointer);
  return out;
}

// Whether a point failed by diverging (not by an invalid spec or an internal error): its
// trace, simulated again, has the samples up to there. A study's trace is that of the nominal
// plant, which may not be the one that diverged: it is not linked.
bool diverged(const PointRecord& p) {
  if (p.status != kFailed || !p.error) return false;
  const json error = json::parse(*p.error, nullptr, false);
  return error.is_object() && error.value("title", "") == "Simulation diverged";
}

json point_json(const SweepSpec& spec, const std::string& sweep_id, const PointRecord& p) {
  const std::string self = "/v1/sweeps/" + sweep_id + "/points/" + std::to_string(p.n);
  json j = {{"n", p.n},
            {"values", values_object(spec, p.values)},
            {"status", p.status},
            {"metrics", optional_json(p.metrics)},
            {"error", optional_json(p.error)}};
  if (p.status == kSucceeded || (diverged(p) && !spec.robust)) {
    j["links"] = {{"trace", self + "/trace"},
                  {"dashboard", self + "/plots/dashboard.svg"},
                  {"animation", self + "/plots/animation.svg"}};
  }
  if (spec.robust && (p.status == kSucceeded || p.status == kFailed)) {
    j["links"]["samples"] = self + "/samples";
  }
  return j;
}

// A study's finished designs in point order, as the planner and the summaries see them.
std::vector<DesignEvaluation> evaluations_of(const std::vector<PointRecord>& points) {
  std::vector<DesignEvaluation> out;
  for (const PointRecord& p : points) {
    if (p.status != kSucceeded && p.status != kFailed) break;
    out.push_back(design_evaluation(p.values, p.status == kSucceeded ? p.metrics : std::nullopt));
  }
  return out;
}

// Most designs a running study's GET summarises (the result so far); beyond, result is null
// until the study ends.
constexpr std::int64_t kLiveResultDesigns = 10000;

json sweep_json(Services& s, const SweepRecord& r, const std::optional<std::string>& best) {
  const SweepSpec spec = spec_of(r);
  const std::map<std::string, std::int64_t> counts = s.store.point_counts(r.id);
  const std::int64_t finished = counts.at(kSucceeded) + counts.at(kFailed) + counts.at(kCanceled);
  // A study counts simulations (designs x robust samples) against its budget.
  const std::int64_t per = spec.simulations_per_point();
  std::int64_t done = finished * per;
  std::int64_t total = spec.mode == SweepMode::kOptimize ? spec.budget : r.total;
  const bool bounded = spec.mode == SweepMode::kSearch || spec.mode == SweepMode::kOptimize;
  if (bounded && !active(r)) total = done;  // the bound, now exact
  json parameters = json::array();
  for (const SweepParameter& p : spec.parameters) parameters.push_back(p.pointer);
  const std::string self = "/v1/sweeps/" + r.id;
  json j = {
      {"id", r.id},
      {"name", r.name ? json(*r.name) : json(nullptr)},
      {"mode", r.mode},
      {"status", r.status},
      {"parameters", parameters},
      {"progress",
       {{"done", done},
        {"total", total},
        {"fraction", total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 0.0}}},
      {"counts", counts},
      {"spec", json::parse(r.spec)},
      {"created_at", r.created_at},
      {"started_at", r.started_at ? json(*r.started_at) : json(nullptr)},
      {"finished_at", r.finished_at ? json(*r.finished_at) : json(nullptr)},
      {"result", optional_json(r.result)},
      {"units", sweep_units(spec)},
      {"error", optional_json(r.error)},
      {"links",
       {{"self", self},
        {"points", self + "/points"},
        {"points_csv", self + "/points?format=csv"},
        {"plot", self + "/plots/" +
                     (spec.mode == SweepMode::kSearch     ? spec.metric
                      : spec.mode == SweepMode::kOptimize ? std::string("convergence")
                                                          : std::string("rms_ee_error")) +
                     ".svg"}}}};
  if (spec.mode == SweepMode::kOptimize) {
    j["links"]["pareto"] = self + "/plots/pareto.svg";
    j["links"]["designs"] = self + "/plots/designs.svg";
    // While it runs, the result so far (the best design or front of what is evaluated); past
    // kLiveResultDesigns designs it would cost every poll too much, so it waits for the end.
    if (active(r) && finished <= kLiveResultDesigns) {
      j["result"] = summarize_study(spec, evaluations_of(s.store.points(r.id)));
      j["result"]["stopped"] = nullptr;
    }
  }
  const std::optional<Bounds> bounds = base_bounds(s, spec);
  j["bounds"] = bounds ? to_json(*bounds) : json(nullptr);
  if (j["result"].is_object() && bounds && spec.parameters[0].pointer == "/controller/tau0") {
    j["result"]["tau0_min"] = bounds->tau0_min;
  }
  if (best) {
    std::optional<PointRecord> best_point;
    double best_value = 0.0;
    for (const PointRecord& p : s.store.points(r.id)) {
      const std::optional<double> v = metric_of(p, *best);
      if (v && (!best_point || *v < best_value)) {
        best_point = p;
        best_value = *v;
      }
    }
    j["best"] = best_point ? json{{"metric", *best},
                                  {"value", best_value},
                                  {"point", point_json(spec, r.id, *best_point)}}
                           : json(nullptr);
  }
  return j;
}

Response sweep_response(Services& s, int status, const SweepRecord& r,
                        const std::optional<std::string>& best = std::nullopt) {
  Response response = json_response(status, sweep_json(s, r, best));
  if (active(r)) response.set_header("Retry-After", "1");
  return response;
}

Response post_sweep(Services& s, const Request& request) {
  require_token(request, s.config);
  if (s.draining) {
    throw ApiError(503, "", "the server is shutting down and accepts no new sweeps")
        .with_header("Retry-After", "5");
  }
  require_json_body(request);
  const std::optional<std::string> key = idempotency_key(request);
  const SweepSpec spec = parse_sweep_spec_text(request.body);
  const auto replay = [&](const SweepRecord& existing) {
    if (existing.spec != spec.request) {
      throw ApiError(422, "",
                     "Idempotency-Key '" + *key +
                         "' was already used for a sweep with another body (sweep " + existing.id +
                         ")",
                     {{"", "the body differs from the one first sent with this key"}});
    }
    return sweep_response(s, 200, existing).set_header("Location", "/v1/sweeps/" + existing.id);
  };
  if (key) {
    if (const std::optional<SweepRecord> existing = s.store.find_sweep_by_key(*key)) {
      return replay(*existing);
    }
  }
  std::vector<std::string> values;
  for (const json& v : expand_points(spec)) values.push_back(v.dump());
  SweepRecord record;
  record.id = new_id();
  record.name = spec.name;
  record.mode = mode_name(spec.mode);
  record.spec = spec.request;
  record.idempotency_key = key;
  record.total = spec.total_points();
  record.created_at = now_rfc3339();
  std::optional<SweepRecord> stored;
  // The check and the insert as one step on every node's behalf.
  const bool admitted = s.store.admit_sweep([&] {
    std::string why;
    std::optional<JobRunner::SweepSlot> slot =
        s.runner.reserve_sweep(spec.total_points() * spec.simulations_per_point(),
                               s.config.max_active_sweeps, s.config.max_queued_simulations, why);
    if (!slot) {
      throw ApiError(503, "Too many sweeps", "the server runs enough sweeps now: " + why)
          .with_header("Retry-After", "10");
    }
    stored = s.store.insert_sweep(record, values);
    if (stored->id == record.id) s.runner.submit_sweep(stored->id, std::move(*slot));
  });
  if (!admitted) {
    throw ApiError(503, "",
                   "another node has been admitting a sweep for seconds (stalled?); retry")
        .with_header("Retry-After", "1");
  }
  if (stored->id != record.id) return replay(*stored);  // a concurrent request with the key won
  return sweep_response(s, 202, *stored).set_header("Location", "/v1/sweeps/" + stored->id);
}

Response get_sweep(Services& s, const Request& request) {
  std::optional<std::string> best;
  if (request.query_param("best")) best = metric_param(request, "best");
  const std::string& id = request.param("id");
  std::optional<SweepRecord> sweep;
  wait_for(s, request, id, [&] {
    sweep = find_sweep(s, id);
    return !active(*sweep);
  });
  return sweep_response(s, 200, *sweep, best);
}

Response sweep_events(Services& s, const Request& request) {
  const std::string id = request.param("id");
  return event_stream(s, id,
                      [&s, id] { return sweep_json(s, find_sweep(s, id), std::nullopt); });
}

Response list_sweeps(Services& s, const Request& request) {
  const int limit = parse_limit(request);
  const std::optional<std::int64_t> before = parse_cursor(request);
  std::vector<SweepRecord> rows = s.store.list_sweeps(limit + 1, before);
  const bool more = rows.size() > static_cast<std::size_t>(limit);
  if (more) rows.pop_back();
  json body = {{"sweeps", json::array()}};
  for (const SweepRecord& r : rows) body["sweeps"].push_back(sweep_json(s, r, std::nullopt));
  if (more) body["next_cursor"] = std::to_string(rows.back().seq);
  return json_response(200, body);
}

Response delete_sweep(Services& s, const Request& request) {
  require_token(request, s.config);
  const std::string& id = request.param("id");
  find_sweep(s, id);
  switch (s.runner.cancel_sweep(id)) {
    case JobRunner::CancelResult::kCanceledQueued:
      return sweep_response(s, 200, find_sweep(s, id));
    case JobRunner::CancelResult::kStopping:
      return sweep_response(s, 202, find_sweep(s, id));
    case JobRunner::CancelResult::kNotActive:
      break;
  }
  if (!s.store.remove_sweep(id)) throw ApiError(404, "", "no sweep with id '" + id + "'");
  s.changes.notify(id);  // its waiters answer 404, its streams close
  Response r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

// CSV cell of a value: numbers as numbers, anything else as quoted JSON.
std::string csv_cell(const json& v) {
  if (v.is_number()) return format_double(v.get<double>());
  if (v.is_null()) return "";
  std::string text = v.is_string() ? v.get<std::string>() : v.dump();
  std::string out = "\"";
  for (const char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

Response get_points(Services& s, const Request& request) {
  const SweepRecord r = find_sweep(s, request.param("id"));
  const SweepSpec spec = spec_of(r);
  const std::string format = csv_or_json(request);
  const std::vector<PointRecord> points = s.store.points(r.id);
  Response response;
  if (format == "json") {
    json body = {{"sweep", r.id},
                 {"status", r.status},
                 {"units", sweep_units(spec)},
                 {"points", json::array()}};
    for (const PointRecord& p : points) body["points"].push_back(point_json(spec, r.id, p));
    response = json_response(200, body);
  } else {
    // Array values (e.g. /controller/c) get one column per component, so the file loads into
    // a spreadsheet or pandas as plain numbers.
    std::vector<std::size_t> widths(spec.parameters.size(), 0);
    std::vector<json> all_values;
    for (const PointRecord& p : points) {
      all_values.push_back(json::parse(p.values));
      for (std::size_t i = 0; i < widths.size(); ++i) {
        const json& v = all_values.back().at(i);
        if (v.is_array() &&
            std::all_of(v.begin(), v.end(), [](const json& x) { return x.is_number(); })) {
          widths[i] = std::max(widths[i], v.size());
        }
      }
    }
    std::string& out = response.body;
    out = "n";
    for (std::size_t i = 0; i < widths.size(); ++i) {
      if (widths[i] == 0) {
        out += "," + spec.parameters[i].pointer;
      } else {
        for (std::size_t k = 0; k < widths[i]; ++k)
          out += "," + spec.parameters[i].pointer + "/" + std::to_string(k);
      }
    }
    out += ",status";
    // Metric columns carry their units as a trace's do (rms_ee_error_m); a parameter column is
    // the field's JSON Pointer, whose unit is the job schema's (and in the JSON's `units`).
    for (const std::string& m : metric_names()) out += "," + units::metric_column(m);
    out += ",error\n";
    for (std::size_t row = 0; row < points.size(); ++row) {
      const PointRecord& p = points[row];
      out += std::to_string(p.n);
      for (std::size_t i = 0; i < widths.size(); ++i) {
        const json& v = all_values[row].at(i);
        if (widths[i] == 0) {
          out += "," + csv_cell(v);
        } else {
          for (std::size_t k = 0; k < widths[i]; ++k)
            out += "," + (k < v.size() ? csv_cell(v[k]) : "");
        }
      }
      out += "," + p.status;
      const json metrics = optional_json(p.metrics);
      for (const std::string& m : metric_names()) {
        out +=
            "," + (metrics.is_object() ? csv_cell(metrics.value(m, json(nullptr))) : std::string());
      }
      const json error = optional_json(p.error);
      out += "," + (error.is_object() ? csv_cell(error.value("detail", json(""))) : std::string()) +
             "\n";
    }
    response.content_type = "text/csv; charset=utf-8";
    response.set_header("Content-Disposition", "inline; filename=\"sweep-" + r.id + ".csv\"");
  }
  if (active(r)) response.set_header("Retry-After", "1");
  return response;
}

// A point as a run the trace and plot answers understand: its job spec, metrics and bounds.
// A succeeded point's trace is simulated again on demand (the core is deterministic); a
// diverged one's at once, since how far it got is part of the record (its samples, its
// metrics over them), as a diverged job's is.
struct PointRun {
  JobRecord record;
  JobSpec job;
  std::shared_ptr<const Trace> trace;  ///< the samples of a diverged point, else null
};

// The point {n} of the request's sweep; 404 when there is none.
PointRecord find_point(Services& s, const SweepRecord& r, const std::string& n_text) {
  std::int64_t n = -1;
  const auto [end, ec] = std::from_chars(n_text.data(), n_text.data() + n_text.size(), n);
  if (ec != std::errc() || end != n_text.data() + n_text.size() || n < 0) {
    throw ApiError(404, "", "no point '" + n_text + "' (points are numbered from 0)");
  }
  std::optional<PointRecord> p = s.store.point(r.id, n);
  if (!p) throw ApiError(404, "", "sweep " + r.id + " has no point " + n_text);
  return *p;
}

PointRun point_run(Services& s, const Request& request) {
  const SweepRecord r = find_sweep(s, request.param("id"));
  const std::string& n_text = request.param("n");
  const std::optional<PointRecord> p = find_point(s, r, n_text);
  const std::string which = "point " + n_text + " of sweep " + r.id;
  if (p->status != kSucceeded && !diverged(*p)) {
    ApiError e(409, "",
               which + " is " + p->status +
                   ": traces and plots exist for succeeded points and for diverged ones (up to "
                   "the divergence)");
    if (p->status == kQueued || p->status == kRunning) e.with_header("Retry-After", "1");
    throw e;
  }
  const SweepSpec spec = spec_of(r);
  PointRun run{JobRecord{}, point_job(spec, json::parse(p->values)), nullptr};
  // From the parsed number: /points/07 and /points/7 are one point (one cache entry).
  run.record.id = r.id + "-p" + std::to_string(p->n);
  run.record.status = kSucceeded;
  run.record.name = (r.name ? *r.name + " " : std::string()) + "point " + n_text;
  run.record.spec = to_json(run.job).dump();
  run.record.metrics = p->metrics;
  run.record.finished_at = r.created_at;  // a point's result never changes once finished
  if (p->status == kFailed) {
    Result again = simulate(run.job.scenario);
    if (again.outcome != Outcome::kDiverged || again.trace.empty()) {
      throw ApiError(409, "",
                     which + " failed, but its nominal plant " +
                         (again.outcome == Outcome::kDiverged
                              ? "diverged before its first sample"
                              : "does not diverge (a robust sample did; see its error)") +
                         ": there is no trace to show");
    }
    run.record.status = kFailed;
    run.record.samples = static_cast<std::int64_t>(again.trace.size());
    run.record.metrics = to_json(again.metrics).dump();  // over its samples, as a job's
    run.trace = std::make_shared<const Trace>(std::move(again.trace));
  }
  try {
    run.record.bounds =
        to_json(s.bounds.get(run.job.scenario.robot, run.job.scenario.trajectory)).dump();
  } catch (const std::exception&) {
    // The dashboard shows tau0_min when it can; a point without it still plots.
  }
  return run;
}

Trace simulate_point(const JobSpec& job) {
  Result result = simulate(job.scenario);
  if (result.outcome != Outcome::kSucceeded) {
    throw ApiError(500, "", "the point did not simulate again as it first did: " + result.message);
  }
  return std::move(result.trace);
}

// The point's samples: a diverged point's as point_run found them, a succeeded one's simulated
// again, or kept from when it last was (ResimulationCache: a point's spec never changes).
std::shared_ptr<const Trace> point_samples(Services& s, const PointRun& run) {
  if (run.trace) return run.trace;
  return s.resimulated.get(run.record.id, [&] { return simulate_point(run.job); });
}

Trace point_trace(Services& s, const PointRun& run) {
  return *point_samples(s, run);
}

Response get_point_trace(Services& s, const Request& request) {
  const PointRun run = point_run(s, request);
  if (!run.trace && run.job.scenario.sample_count() > kHeldResimulationSamples) {
    // Too long to hold: simulated again on every pass of the answer, a block at a time.
    auto streamed = std::make_shared<const StreamedResimulation>(streamed_run(run.job.scenario));
    return trace_answer(s, request, run.record, [streamed] { return streamed->open(); });
  }
  // Simulated once (or kept from an earlier request) and shared by the passes of a streamed
  // answer.
  auto trace = std::make_shared<std::shared_ptr<const Trace>>(run.trace);
  const bool complete = !run.trace;
  return trace_answer(s, request, run.record, [&s, run, trace, complete] {
    if (!*trace) *trace = point_samples(s, run);
    return memory_samples(*trace, complete);
  });
}

Response get_point_plot(Services& s, const Request& request) {
  const PointRun run = point_run(s, request);
  return plot_answer(s, request, run.record,
                     [&](TraceProvenance&) { return point_trace(s, run); });
}

Response get_point_animation(Services& s, const Request& request) {
  const PointRun run = point_run(s, request);
  return animation_answer(s, request, run.record,
                          [&](TraceProvenance&) { return point_trace(s, run); });
}

Response get_point_samples(Services& s, const Request& request) {
  const SweepRecord r = find_sweep(s, request.param("id"));
  const SweepSpec spec = spec_of(r);
  if (!spec.robust) {
    throw ApiError(404, "",
                   "sweep " + r.id +
                       " has no robust samples (only a study with "
                       "\"robust\" evaluates a design on several plants)");
  }
  const PointRecord p = find_point(s, r, request.param("n"));
  json body = {{"sweep", r.id},
               {"n", p.n},
               {"values", values_object(spec, p.values)},
               {"status", p.status},
               {"aggregate", aggregate_name(spec.robust->aggregate)},
               {"metrics", optional_json(p.metrics)},
               {"samples", p.samples ? json::parse(*p.samples) : json::array()}};
  Response response = json_response(200, body);
  if (p.status == kQueued || p.status == kRunning) response.set_header("Retry-After", "1");
  return response;
}

// The plots of a study: convergence, pareto and designs, or {metric}.svg against the
// evaluation number.
Response study_plot(Services& s, const Request& request, const SweepRecord& r,
                    const SweepSpec& spec, const std::string& name) {
  // Each study plot takes only the parameters that shape it (x and y pick the pareto plot's
  // objectives, color colours the pareto and designs plots, scale a metric's plot).
  static const std::vector<std::string> kConvergence = {"width", "height"};
  static const std::vector<std::string> kPareto = {"width", "height", "x", "y", "color"};
  static const std::vector<std::string> kDesigns = {"width", "height", "color"};
  reject_unknown_query(request, name == "convergence" ? kConvergence
                                : name == "pareto"    ? kPareto
                                : name == "designs"   ? kDesigns
                                                      : kMetricPlotQuery);
  const int width = size_param(request, "width", plots::kDefaultWidth);
  const int height = size_param(request, "height", plots::kDefaultHeight);
  const std::vector<PointRecord> points = s.store.points(r.id);
  const std::vector<DesignEvaluation> evaluations = evaluations_of(points);
  std::vector<DesignScore> scores;
  for (const DesignEvaluation& e : evaluations) scores.push_back(score_design(spec, e));
  std::vector<bool> front(scores.size(), false);
  if (spec.objectives.size() == 1) {
    if (const std::optional<std::size_t> best = best_design(scores)) front[*best] = true;
  } else {
    for (const std::size_t i : pareto_front(scores)) front[i] = true;
  }
  const std::string label = r.name ? *r.name : "study " + r.id.substr(0, 8);
  const auto metric_value = [](const DesignEvaluation& e,
                               const std::string& metric) -> std::optional<double> {
    if (!e.metrics) return std::nullopt;
    const auto it = e.metrics->find(metric);
    if (it == e.metrics->end() || !it->is_number()) return std::nullopt;
    return it->get<double>();
  };
  // ?color= a varied parameter (pareto) or a metric (designs).
  const auto colour_of = [&](const std::string& key, std::size_t i) -> std::optional<double> {
    for (std::size_t p = 0; p < spec.parameters.size(); ++p) {
      if (spec.parameters[p].pointer == key) return evaluations[i].values[p];
    }
    return metric_value(evaluations[i], key);
  };
  const auto colour_param = [&](const std::string& fallback) {
    const std::string key = request.query_param("color").value_or(fallback);
    const bool known =
        is_metric(key) || std::any_of(spec.parameters.begin(), spec.parameters.end(),
                                      [&](const SweepParameter& p) { return p.pointer == key; });
    if (!known) {
      std::string list;
      for (const SweepParameter& p : spec.parameters) list += p.pointer + ", ";
      throw ApiError(
          400, "", "color must be a varied parameter (" + list + ") or a metric, got '" + key + "'",
          {{"/color", "unknown parameter or metric '" + key + "'"}});
    }
    return key;
  };
  Response response;
  response.content_type = "image/svg+xml";
  if (name == "convergence") {
    std::vector<plots::Point> line;
    for (const ConvergencePoint& c : study_convergence(spec, evaluations)) {
      if (c.value) line.push_back({static_cast<double>(c.simulations), *c.value});
    }
    const bool single = spec.objectives.size() == 1;
    response.body = plots::render_convergence(
        label + ": " +
            (single ? "best feasible " + spec.objectives[0] : "hypervolume of the front"),
        single ? metric_label(spec.objectives[0])
               : "hypervolume (objectives scaled to [0, 1], ref 1.1)",
        line, width, height);
  } else if (name == "pareto") {
    const std::string x = request.query_param("x").value_or(spec.objectives[0]);
    const std::string y = request.query_param("y").value_or(
        spec.objectives.size() > 1 ? spec.objectives[1] : std::string("rms_ee_error"));
    for (const auto& [param, value] : {std::pair{"x", x}, std::pair{"y", y}}) {
      if (!is_metric(value)) {
        throw ApiError(400, "",
                       std::string(param) + " must be a metric name (" + metric_list() +
                           "), got '" + value + "'",
                       {{std::string("/") + param, "unknown metric '" + value + "'"}});
      }
    }
    const std::string colour = colour_param(spec.parameters[0].pointer);
    std::vector<plots::StudyPlotDesign> designs;
    for (std::size_t i = 0; i < evaluations.size(); ++i) {
      designs.push_back({static_cast<std::int64_t>(i),
                         {metric_value(evaluations[i], x), metric_value(evaluations[i], y)},
                         scores[i].feasible,
                         front[i],
                         colour_of(colour, i)});
    }
    response.body = plots::render_pareto(label + ": " + y + " against " + x + " (" +
                                             std::to_string(evaluations.size()) + " designs)",
                                         metric_label(x), metric_label(y), axis_label(colour),
                                         designs, width, height);
  } else if (name == "designs") {
    std::vector<std::string> axes;
    std::vector<bool> log_axes;
    for (const SweepParameter& p : spec.parameters) {
      axes.push_back(field_label(p.pointer));
      log_axes.push_back(p.log_scale);
    }
    for (const std::string& o : spec.objectives) {
      axes.push_back(metric_label(o));
      log_axes.push_back(false);
    }
    const std::string colour = colour_param(spec.objectives[0]);
    std::vector<plots::StudyPlotDesign> designs;
    for (std::size_t i = 0; i < evaluations.size(); ++i) {
      plots::StudyPlotDesign d{
          static_cast<std::int64_t>(i), {}, scores[i].feasible, front[i], colour_of(colour, i)};
      for (const double v : evaluations[i].values) d.axes.push_back(v);
      for (const std::string& o : spec.objectives)
        d.axes.push_back(metric_value(evaluations[i], o));
      designs.push_back(std::move(d));
    }
    response.body =
        plots::render_designs(label + ": " + std::to_string(evaluations.size()) + " designs", axes,
                              log_axes, axis_label(colour), designs, width, height);
  } else {
    std::vector<plots::Point> feasible, infeasible;
    for (std::size_t i = 0; i < evaluations.size(); ++i) {
      const std::optional<double> v = metric_value(evaluations[i], name);
      if (!v) continue;
      const plots::Point p{
          static_cast<double>(static_cast<std::int64_t>(i + 1) * spec.simulations_per_point()), *v};
      (scores[i].feasible ? feasible : infeasible).push_back(p);
    }
    plots::Chart chart;
    chart.title = label + ": " + name + " of each design";
    chart.x_label = "simulations";
    chart.y_label = metric_label(name);
    chart.tight_x = false;
    chart.log_y = request.query_param("scale").value_or("linear") == "log";
    plots::Series a;
    a.name = "feasible";
    a.dots = true;
    a.line = false;
    a.points = feasible;
    plots::Series b;
    b.name = "infeasible";
    b.colour = "#bdbdbd";
    b.dots = true;
    b.line = false;
    b.points = infeasible;
    chart.series = {b, a};
    response.body = plots::svg_document(width, height, chart.title,
                                        plots::render_chart(chart, 0, 0, width, height));
  }
  return response;
}

// A plot of a sweep: rendered each time while the sweep runs; once it has finished it never
// changes, so it is served as immutable (ETag, 304, the response cache).
template <class Render>
Response sweep_plot_answer(Services& s, const Request& request, const SweepRecord& r,
                           const Render& render) {
  if (active(r)) return render();
  JobRecord identity;
  identity.id = r.id;
  identity.finished_at = r.finished_at;
  const std::string etag = etag_for({&identity}, request);
  return serve_immutable(s, request, etag, [&] {
    Response response = render();
    return immutable(response, etag);
  });
}

Response get_sweep_plot(Services& s, const Request& request) {
  const SweepRecord r = find_sweep(s, request.param("id"));
  std::string metric = request.param("metric");
  if (r.mode == "optimize") {
    const std::string name = metric.ends_with(".svg") ? metric.substr(0, metric.size() - 4) : "";
    if (name != "convergence" && name != "pareto" && name != "designs" && !is_metric(name)) {
      throw ApiError(404, "",
                     "no study plot '" + metric +
                         "'; plots are convergence.svg, pareto.svg, designs.svg and {metric}.svg "
                         "for " +
                         metric_list());
    }
    const SweepSpec spec = spec_of(r);
    return sweep_plot_answer(s, request, r, [&] { return study_plot(s, request, r, spec, name); });
  }
  if (!metric.ends_with(".svg") || !is_metric(metric.substr(0, metric.size() - 4))) {
    throw ApiError(404, "",
                   "no sweep plot '" + metric + "'; plots are {metric}.svg for " + metric_list());
  }
  metric.resize(metric.size() - 4);
  reject_unknown_query(request, kMetricPlotQuery);
  const SweepSpec spec = spec_of(r);
  if (spec.mode == SweepMode::kGrid && spec.parameters.size() > 2) {
    throw ApiError(409, "",
                   "this grid varies " + std::to_string(spec.parameters.size()) +
                       " parameters; a plot shows one (line) or two (heatmap): use the points CSV");
  }
  const int width = size_param(request, "width", plots::kDefaultWidth);
  const int height = size_param(request, "height", plots::kDefaultHeight);
  const std::string scale = request.query_param("scale").value_or("linear");
  if (scale != "linear" && scale != "log") {
    throw ApiError(400, "", "scale must be linear or log, got '" + scale + "'",
                   {{"/scale", "must be linear or log"}});
  }
  return sweep_plot_answer(s, request, r, [&] {
    plots::SweepPlotInput in;
    in.title = (r.name ? *r.name : "sweep " + r.id.substr(0, 8)) + ": " + metric;
    in.mode = r.mode;
    in.metric = metric;
    in.metric_label = metric_label(metric);
    for (const SweepParameter& p : spec.parameters) {
      in.parameters.push_back(p.pointer);
      in.parameter_labels.push_back(field_label(p.pointer));
      in.log_scale.push_back(p.log_scale);
    }
    for (const PointRecord& p : s.store.points(r.id)) {
      plots::SweepPlotPoint pp;
      const json values = json::parse(p.values);
      for (const json& v : values) {
        pp.x.push_back(v.is_number() ? std::optional<double>(v.get<double>()) : std::nullopt);
        pp.x_text.push_back(value_label(v));
      }
      pp.metric = metric_of(p, metric);
      pp.failed = p.status == kFailed;
      in.points.push_back(std::move(pp));
    }
    if (const std::optional<Bounds> b = base_bounds(s, spec)) in.tau0_min = b->tau0_min;
    if (spec.mode == SweepMode::kSearch) {
      in.target = spec.target;
      const json result = optional_json(r.result);
      if (result.is_object()) in.found = result["value"].get<double>();
    }
    Response response;
    response.content_type = "image/svg+xml";
    response.body = plots::render_sweep_plot(in, width, height, scale == "log");
    return response;
  });
}

}  // namespace

void add_sweep_routes(Router& router, Services& s) {
  router.add("POST", "/v1/sweeps", [&s](const Request& r) { return post_sweep(s, r); });
  router.add("GET", "/v1/sweeps", [&s](const Request& r) { return list_sweeps(s, r); },
             {"limit", "cursor"});
  router.add("GET", "/v1/sweeps/{id}", [&s](const Request& r) { return get_sweep(s, r); },
             {"best", "wait"});
  router.add("GET", "/v1/sweeps/{id}/events",
             [&s](const Request& r) { return sweep_events(s, r); });
  router.add("DELETE", "/v1/sweeps/{id}", [&s](const Request& r) { return delete_sweep(s, r); });
  router.add("GET", "/v1/sweeps/{id}/points", [&s](const Request& r) { return get_points(s, r); },
             {"format"});
  router.add("GET", "/v1/sweeps/{id}/points/{n}/trace",
             [&s](const Request& r) { return get_point_trace(s, r); }, kTraceQuery);
  router.add("GET", "/v1/sweeps/{id}/points/{n}/samples",
             [&s](const Request& r) { return get_point_samples(s, r); });
  // Before {kind}: the first route that matches answers.
  router.add("GET", "/v1/sweeps/{id}/points/{n}/plots/animation.svg",
             [&s](const Request& r) { return get_point_animation(s, r); }, kAnimationQuery);
  router.add("GET", "/v1/sweeps/{id}/points/{n}/plots/{kind}",
             [&s](const Request& r) { return get_point_plot(s, r); },
             Router::QueryOf(plot_query));
  router.add("GET", "/v1/sweeps/{id}/plots/{metric}",
             [&s](const Request& r) { return get_sweep_plot(s, r); },
             {"width", "height", "scale", "x", "y", "color"});
}

}  // namespace smcsim::server
