#include "api/jobs_api.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <optional>
#include <utility>

#include <nlohmann/json.hpp>

#include "api/api_common.hpp"
#include "api/live.hpp"
#include "api/problem.hpp"
#include "api/resimulation_cache.hpp"
#include "api/report.hpp"
#include "api/response_cache.hpp"
#include "api/trace_source.hpp"
#include "build_info.hpp"
#include "jobs/bounds_cache.hpp"
#include "jobs/change_feed.hpp"
#include "jobs/job_runner.hpp"
#include "jobs/job_spec.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "plots/plots.hpp"
#include "schemas.hpp"
#include "smcsim/bounds.hpp"
#include "smcsim/chattering.hpp"
#include "smcsim/controllers.hpp"
#include "store/store.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

// A run that stopped early (diverged, canceled) got as far as its last sample. A job running
// on another node: as far as that node last published.
double progress_of(const JobRecord& r, const json& spec, const JobRunner& runner) {
  if (r.status == kSucceeded) return 1.0;
  if (r.status == kRunning) return runner.progress(r.id).value_or(r.progress.value_or(0.0));
  if (results_complete(r) == false) {
    const double duration = spec.at("simulation").at("duration").get<double>();
    return std::clamp(last_sample_time(spec, r.samples) / duration, 0.0, 1.0);
  }
  return 0.0;
}

// Where the job's results are: every plot kind, the animation and the report beside the
// trace. They answer once the job has finished with samples (409 before).
json links_json(const std::string& self) {
  json plots = json::object();
  for (const std::string_view kind : plots::kPlotKinds) {
    plots[std::string(kind)] = self + "/plots/" + std::string(kind) + ".svg";
  }
  plots["animation"] = self + "/plots/animation.svg";
  return {{"self", self},
          {"trace", self + "/trace"},
          {"trace_csv", self + "/trace?format=csv"},
          {"plots", std::move(plots)},
          {"report", self + "/report"}};
}

// What simulated the job: null until it ran; a commit unknown (null) for jobs stored before
// schema 5.
json software_json(const JobRecord& r) {
  if (!r.software) return nullptr;
  return {{"version", *r.software},
          {"commit", r.software_commit ? json(*r.software_commit) : json(nullptr)}};
}

// What the describing function predicts of the job's chattering (smcsim/chattering.hpp): a
// function of the spec, so computed where it is answered rather than stored. Only the
// componentwise law can have one; for the others the answer depends on the law alone, so their
// specs (most jobs, and every page of a list) are not parsed again for it.
json chattering_prediction_json(const json& spec) {
  try {
    const auto controller = spec.find("controller");
    const std::string type = controller != spec.end() && controller->is_object()
                                 ? controller->value("type", std::string("unit_vector"))
                                 : std::string("unit_vector");
    if (type == "unit_vector" || type == "super_twisting" || type == "computed_torque") {
      Scenario law_only;
      if (type == "super_twisting") law_only.controller = SuperTwisting{};
      if (type == "computed_torque") law_only.controller = ComputedTorque{};
      return to_json(predict_chattering(law_only));
    }
    return to_json(predict_chattering(parse_job_spec(spec).scenario));
  } catch (const std::exception&) {
    return nullptr;  // a spec this build no longer reads
  }
}

json job_json(const JobRecord& r, const JobRunner& runner) {
  const std::string self = "/v1/jobs/" + r.id;
  json spec = json::parse(r.spec);
  json prediction = chattering_prediction_json(spec);
  const double progress = progress_of(r, spec, runner);
  const std::optional<bool> complete = results_complete(r);
  return {{"id", r.id},
          {"name", r.name ? json(*r.name) : json(nullptr)},
          {"status", r.status},
          {"spec", std::move(spec)},
          {"created_at", r.created_at},
          {"started_at", r.started_at ? json(*r.started_at) : json(nullptr)},
          {"finished_at", r.finished_at ? json(*r.finished_at) : json(nullptr)},
          {"progress", progress},
          {"samples", r.samples},
          {"complete", complete ? json(*complete) : json(nullptr)},
          {"metrics", optional_json(r.metrics)},
          {"bounds", optional_json(r.bounds)},
          {"chattering_prediction", std::move(prediction)},
          {"units", units_json()},
          {"error", optional_json(r.error)},
          {"software", software_json(r)},
          {"links", links_json(self)}};
}

bool finished(const JobRecord& r) {
  return r.status != kQueued && r.status != kRunning;
}

Response job_response(int status, const JobRecord& r, const JobRunner& runner) {
  Response response = json_response(status, job_json(r, runner));
  if (!finished(r)) response.set_header("Retry-After", "1");
  return response;
}

JobRecord find_job(Services& s, const std::string& id) {
  if (!valid_job_id(id)) {
    throw ApiError(404, "", "no job with id '" + id + "' (ids are 32 hexadecimal digits)");
  }
  std::optional<JobRecord> r = s.store.find(id);
  if (!r) throw ApiError(404, "", "no job with id '" + id + "'");
  return *r;
}

// --- traces ------------------------------------------------------------------------------------

// Why a job's trace is simulated again rather than read: evicted by --trace-retention, or
// stored by a build whose replay this one does not reproduce.
std::string resimulation_reason(const TraceInfo& info) {
  return info.evicted ? "was evicted (--trace-retention)" : "does not decode in this build";
}

// A trace simulated again, on the asking thread as a sweep point's is, sharing the workers'
// desired paths.
Resimulation resimulate_job(Services& s, const JobRecord& job, const TraceInfo& info) {
  Resimulation again = resimulate(job, info, &s.runner.desired(), resimulation_reason(info));
  s.metrics.observe_resimulation(!again.provenance.differs);
  return again;
}

// The stored trace of a job is served from the store when it is held and decodes here.
bool serve_stored(Services& s, const JobRecord& job, const TraceInfo& info) {
  return !info.evicted && decodes_here(s.store, job, info, s.verdicts);
}

// The samples of a finished job, pass after pass: its stored trace, or, once --trace-retention
// has evicted it (or when it does not decode in this build), the job simulated again: on the
// first pass, and held for the passes of a streamed answer; a trace above
// kHeldResimulationSamples is simulated again on every pass instead, never held. A trace
// evicted between two passes is not mixed with a re-simulation: the later pass fails as on a
// deleted trace, and the transfer aborts.
TraceSourceFactory job_samples(Services& s, const JobRecord& job) {
  struct State {
    std::shared_ptr<const Resimulation> again;
    std::shared_ptr<const StreamedResimulation> streamed;
    bool stored = false;
  };
  auto state = std::make_shared<State>();
  return [&s, job, state]() -> std::unique_ptr<SampleSource> {
    if (state->streamed) return state->streamed->open();
    if (!state->again) {
      const std::optional<TraceInfo> info = s.store.trace_info(job.id);
      if (!info) return nullptr;
      if (state->stored || serve_stored(s, job, *info)) {
        if (info->evicted) throw StoreError("the trace was evicted while it was read");
        state->stored = true;
        return stored_samples(s.store, job, *info);
      }
      if (info->header.samples > kHeldResimulationSamples) {
        state->streamed = std::make_shared<const StreamedResimulation>(
            resimulate_streamed(job, *info, resimulation_reason(*info)));
        s.metrics.observe_resimulation(!state->streamed->provenance.differs);
        return state->streamed->open();
      }
      state->again = std::make_shared<const Resimulation>(resimulate_job(s, job, *info));
    }
    const std::shared_ptr<const Resimulation>& again = state->again;
    return memory_samples(std::shared_ptr<const Trace>(again, &again->trace), again->complete,
                          again->provenance);
  };
}

// Every sample of a finished job's trace, for plots and the report: read from the store, or
// simulated again when evicted or not decodable here (`provenance` says so).
Trace load_trace(Services& s, const JobRecord& job, TraceProvenance& provenance) {
  const std::optional<TraceInfo> info = s.store.trace_info(job.id);
  if (!info) throw ApiError(404, "", "job " + job.id + " has no stored trace");
  if (!serve_stored(s, job, *info)) {
    Resimulation again = resimulate_job(s, job, *info);
    provenance.merge(again.provenance);
    return std::move(again.trace);
  }
  const std::unique_ptr<SampleSource> source = stored_samples(s.store, job, *info);
  return read_all(*source);
}

// --- handlers ----------------------------------------------------------------------------------

Response post_job(Services& s, const Request& request) {
  require_token(request, s.config);
  if (s.draining) {
    throw ApiError(503, "", "the server is shutting down and accepts no new jobs")
        .with_header("Retry-After", "5");
  }
  require_json_body(request);
  const std::optional<std::string> key = idempotency_key(request);
  JobSpec spec = parse_job_spec_text(request.body);
  resolve(spec);
  const std::string resolved = to_json(spec).dump();

  const auto replay = [&](const JobRecord& existing) {
    if (existing.spec != resolved) {
      throw ApiError(422, "",
                     "Idempotency-Key '" + *key +
                         "' was already used for a job with another body (job " + existing.id + ")",
                     {{"", "the body differs from the one first sent with this key"}});
    }
    return job_response(200, existing, s.runner).set_header("Location", "/v1/jobs/" + existing.id);
  };
  if (key) {
    if (const std::optional<JobRecord> existing = s.store.find_by_key(*key))
      return replay(*existing);
  }
  const std::string id = new_id();
  // The store counts the queue and inserts in one step, on every node's behalf.
  const std::optional<JobRecord> record =
      s.store.insert(id, spec.name, resolved, key, now_rfc3339(),
                     shape_key(loop_shape(spec.scenario)),
                     static_cast<std::int64_t>(s.config.queue_limit));
  if (!record) {
    throw ApiError(503, "",
                   "the job queue is full (" + std::to_string(s.config.queue_limit) +
                       " queued jobs); retry later")
        .with_header("Retry-After", "5");
  }
  if (record->id != id) return replay(*record);  // a concurrent request with the same key won
  s.runner.submit();
  return job_response(202, *record, s.runner).set_header("Location", "/v1/jobs/" + id);
}

Response get_job(Services& s, const Request& request) {
  const std::string& id = request.param("id");
  std::optional<JobRecord> job;
  wait_for(s, request, id, [&] {
    job = find_job(s, id);
    return finished(*job);
  });
  return job_response(200, *job, s.runner);
}

Response job_events(Services& s, const Request& request) {
  const std::string id = request.param("id");
  return event_stream(s, id, [&s, id] { return job_json(find_job(s, id), s.runner); });
}

Response list_jobs(Services& s, const Request& request) {
  std::optional<std::string> status = request.query_param("status");
  if (status && *status != kQueued && *status != kRunning && *status != kSucceeded &&
      *status != kFailed && *status != kCanceled) {
    throw ApiError(400, "", "status must be one of queued, running, succeeded, failed, canceled",
                   {{"/status", "unknown status '" + *status + "'"}});
  }
  const int limit = parse_limit(request);
  const std::optional<std::int64_t> before = parse_cursor(request);
  std::vector<JobRecord> rows = s.store.list(status, limit + 1, before);
  json body = {{"jobs", json::array()}};
  const bool more = rows.size() > static_cast<std::size_t>(limit);
  if (more) rows.pop_back();
  for (const JobRecord& r : rows) body["jobs"].push_back(job_json(r, s.runner));
  if (more) body["next_cursor"] = std::to_string(rows.back().seq);
  return json_response(200, body);
}

Response delete_job(Services& s, const Request& request) {
  require_token(request, s.config);
  const std::string& id = request.param("id");
  // A job the store has finished is deleted, even in the moment its worker has stored it and
  // not yet let go of it (the runner would still call it running).
  if (!finished(find_job(s, id))) {
    switch (s.runner.cancel(id)) {
      case JobRunner::CancelResult::kCanceledQueued:
        return job_response(200, find_job(s, id), s.runner);
      case JobRunner::CancelResult::kStopping:
        return job_response(202, find_job(s, id), s.runner);
      case JobRunner::CancelResult::kNotActive:
        break;
    }
  }
  if (!s.store.remove(id)) throw ApiError(404, "", "no job with id '" + id + "'");
  s.changes.notify(id);  // its waiters answer 404, its streams close
  Response r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

Response get_trace(Services& s, const Request& request) {
  const std::string& id = request.param("id");
  const JobRecord job = find_job(s, id);
  if (!finished(job)) {
    Response r = problem_response(
        409, "", "job " + id + " is " + job.status + ": its trace is stored once it finishes");
    r.set_header("Retry-After", "1");
    return r;
  }
  if (job.samples == 0) {
    throw ApiError(409, "",
                   "job " + id + " is " + job.status +
                       " and has no trace: it stopped before its first sample (see its error)");
  }
  // A failed (diverged) or canceled job serves the samples it has, marked incomplete.
  return trace_answer(s, request, job, job_samples(s, job));
}

// --- plots -------------------------------------------------------------------------------------

Response get_plot(Services& s, const Request& request) {
  const JobRecord job = find_job(s, request.param("id"));
  return plot_answer(s, request, job,
                     [&](TraceProvenance& provenance) { return load_trace(s, job, provenance); });
}

Response get_animation(Services& s, const Request& request) {
  const JobRecord job = find_job(s, request.param("id"));
  return animation_answer(
      s, request, job, [&](TraceProvenance& provenance) { return load_trace(s, job, provenance); });
}

// 409 unless the run has results (results_complete): queued or running (Retry-After), or
// stopped before its first sample.
void require_results(const JobRecord& job, const std::string& what) {
  if (results_complete(job)) return;
  const bool waiting = job.status == kQueued || job.status == kRunning;
  ApiError e(409, "",
             "job " + job.id + " is " + job.status + ": " + what +
                 (waiting ? " once it has finished"
                          : " only for a run with samples, and it stopped before its first one"));
  if (waiting) e.with_header("Retry-After", "1");
  throw e;
}

Response get_report(Services& s, const Request& request) {
  const JobRecord job = find_job(s, request.param("id"));
  require_results(job, "a report exists");
  const std::string etag = etag_for({&job}, request);
  return serve_immutable(s, request, etag, [&] {
    Response r;
    r.content_type = "text/html; charset=utf-8";
    TraceProvenance provenance;
    r.body = render_report(job, load_trace(s, job, provenance), plot_context(job));
    immutable(r, etag);
    r.set_header("X-Trace-Complete", *results_complete(job) ? "true" : "false");
    provenance.apply(r);
    return r;
  });
}

Response get_compare(Services& s, const Request& request) {
  const std::string kind = request.query_param("kind").value_or("workspace");
  if (std::find(plots::kCompareKinds.begin(), plots::kCompareKinds.end(), kind) ==
      plots::kCompareKinds.end()) {
    throw ApiError(400, "", "kind must be one of " + list_of(plots::kCompareKinds),
                   {{"/kind", "unknown kind '" + kind + "'"}});
  }
  std::vector<std::string> ids;
  for (std::string& id : split_list(request.query_param("jobs").value_or(""))) {
    if (!id.empty()) ids.push_back(std::move(id));
  }
  if (ids.empty() || ids.size() > 8) {
    throw ApiError(
        400, "",
        "jobs must list 1 to 8 job ids separated by commas, got " + std::to_string(ids.size()),
        {{"/jobs", "1 to 8 ids"}});
  }
  std::vector<JobRecord> jobs;
  bool complete = true;
  for (const std::string& id : ids) {
    jobs.push_back(find_job(s, id));
    require_results(jobs.back(), "it can be compared");
    complete = complete && *results_complete(jobs.back());
  }
  const int width = size_param(request, "width", plots::kDefaultWidth);
  const int height = size_param(request, "height", plots::kDefaultHeight);
  const plots::TimeWindow window = time_window(request);
  int joint = 0;  // both
  if (const std::optional<std::string> text = request.query_param("joint")) {
    if (kind != "torques") {
      throw ApiError(400, "", "joint applies to kind=torques only, not to kind=" + kind,
                     {{"/joint", "only with kind=torques"}});
    }
    if (*text != "1" && *text != "2") {
      throw ApiError(400, "", "joint must be 1 or 2, got '" + *text + "'",
                     {{"/joint", "must be 1 or 2"}});
    }
    joint = *text == "1" ? 1 : 2;
  }
  std::vector<const JobRecord*> refs;
  for (const JobRecord& j : jobs) refs.push_back(&j);
  const std::string etag = etag_for(refs, request);
  return serve_immutable(s, request, etag, [&] {
    std::vector<Trace> traces;
    traces.reserve(jobs.size());
    TraceProvenance provenance;
    for (const JobRecord& j : jobs) {
      TraceProvenance one;
      traces.push_back(load_trace(s, j, one));
      provenance.merge(one);
    }
    std::vector<plots::CompareItem> items;
    for (std::size_t i = 0; i < jobs.size(); ++i) {
      items.push_back({&traces[i], plot_context(jobs[i])});
    }
    Response r =
        svg_response(plots::render_compare(kind, items, width, height, joint, window), etag);
    r.set_header("X-Trace-Complete", complete ? "true" : "false");  // false: one stopped early
    provenance.apply(r);
    return r;
  });
}

Response post_bounds(Services& s, const Request& request) {
  require_json_body(request);
  const BoundsRequest b = parse_bounds_request(parse_body_json(request.body));
  nlohmann::json answer = to_json(s.bounds.get(b.robot, b.trajectory, b.xi));
  if (const std::optional<std::string> assumes = bounds_assumption(b.actuator)) {
    answer["assumes"] = *assumes;
  }
  return json_response(200, answer);
}

Response get_schema(const Request& request) {
  // Both /v1/schemas/job and /v1/schemas/job.schema.json, so relative $refs between the
  // schemas resolve against this server too.
  std::string name = request.param("name");
  constexpr std::string_view kSuffix = ".schema.json";
  if (name.size() > kSuffix.size() && name.ends_with(kSuffix)) {
    name.resize(name.size() - kSuffix.size());
  }
  const std::optional<std::string_view> document = schema_document(name);
  if (!document) {
    throw ApiError(404, "",
                   "no schema named '" + request.param("name") + "'; schemas are " +
                       std::string(kSchemaNames));
  }
  Response r;
  r.content_type = "application/schema+json";
  r.body = std::string(*document);
  return r;
}

}  // namespace

std::string format_double(double value) {
  if (!std::isfinite(value)) return "null";
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, end);
}

void add_routes(Router& router, Services& s) {
  router.add("POST", "/v1/jobs", [&s](const Request& r) { return post_job(s, r); });
  router.add("GET", "/v1/jobs", [&s](const Request& r) { return list_jobs(s, r); },
             {"status", "limit", "cursor"});
  router.add("GET", "/v1/jobs/{id}", [&s](const Request& r) { return get_job(s, r); },
             {"wait"});
  router.add("GET", "/v1/jobs/{id}/events", [&s](const Request& r) { return job_events(s, r); });
  router.add("DELETE", "/v1/jobs/{id}", [&s](const Request& r) { return delete_job(s, r); });
  router.add("GET", "/v1/jobs/{id}/trace", [&s](const Request& r) { return get_trace(s, r); },
             kTraceQuery);
  // Before {kind}: the first route that matches answers.
  router.add("GET", "/v1/jobs/{id}/plots/animation.svg",
             [&s](const Request& r) { return get_animation(s, r); }, kAnimationQuery);
  router.add("GET", "/v1/jobs/{id}/plots/{kind}",
             [&s](const Request& r) { return get_plot(s, r); }, Router::QueryOf(plot_query));
  router.add("GET", "/v1/jobs/{id}/report", [&s](const Request& r) { return get_report(s, r); });
  router.add("GET", "/v1/plots/compare.svg", [&s](const Request& r) { return get_compare(s, r); },
             {"jobs", "kind", "joint", "width", "height", "t0", "t1"});
  router.add("POST", "/v1/bounds", [&s](const Request& r) { return post_bounds(s, r); });
  router.add("GET", "/v1/schemas/{name}", get_schema);
  router.add("GET", "/v1/version", [](const Request&) {
    return json_response(200, {{"version", software_version()}, {"commit", software_commit()}});
  });
  router.add("GET", "/openapi.json", [](const Request&) {
    Response r;
    r.body = std::string(kOpenApiDocument);
    return r;
  });
  router.add("GET", "/metrics", [&s](const Request&) {
    Response r;
    r.content_type = "text/plain; version=0.0.4; charset=utf-8";
    const TraceGauges traces{s.store.retained_trace_bytes(), s.store.traces_evicted(),
                             s.store.trace_retention()};
    const LiveGauges live{s.waiters.held(), s.waiters.limit(), s.streams.held(),
                          s.streams.limit()};
    r.body = s.metrics.render(s.store.count_by_status(), s.runner.queue_depth(), traces, live);
    r.body +=
        "# HELP smcsim_point_resimulations_total Sweep points' traces simulated again to answer "
        "a request (the rest came from the cache of them).\n"
        "# TYPE smcsim_point_resimulations_total counter\n"
        "smcsim_point_resimulations_total " +
        std::to_string(s.resimulated.simulations()) +
        "\n"
        "# HELP smcsim_point_resimulation_cache_bytes Bytes of re-simulated traces kept.\n"
        "# TYPE smcsim_point_resimulation_cache_bytes gauge\n"
        "smcsim_point_resimulation_cache_bytes " +
        std::to_string(s.resimulated.bytes()) + "\n";
    return r;
  });
  router.add("GET", "/livez", [](const Request&) {
    return json_response(200, {{"status", "ok"}});
  });
  const auto ready = [&s](const Request&) {
    if (s.draining) {
      return problem_response(503, "", "the server is shutting down")
          .set_header("Retry-After", "1");
    }
    if (!s.runner.workers_alive())
      return problem_response(503, "", "the worker pool is not running");
    if (!s.store.healthy()) return problem_response(503, "", "the database does not answer");
    return json_response(200, {{"status", "ok"}});
  };
  router.add("GET", "/readyz", ready);
  router.add("GET", "/healthz", ready);
}

}  // namespace smcsim::server
