#include "api/jobs_api.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <mutex>
#include <random>

#include <nlohmann/json.hpp>

#include "api/problem.hpp"
#include "api/report.hpp"
#include "api/response_cache.hpp"
#include "jobs/bounds_cache.hpp"
#include "jobs/job_runner.hpp"
#include "jobs/job_spec.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "plots/plots.hpp"
#include "schemas.hpp"
#include "smcsim/bounds.hpp"
#include "smcsim/controllers.hpp"
#include "store/job_store.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 500;
constexpr std::size_t kMaxIdempotencyKeyLength = 200;

Response json_response(int status, const json& body) {
  Response r;
  r.status = status;
  r.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

std::string new_job_id() {
  static std::mutex mutex;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard lock(mutex);
  char out[33];
  for (int half = 0; half < 2; ++half) {
    std::snprintf(out + 16 * half, 17, "%016llx", static_cast<unsigned long long>(rng()));
  }
  return std::string(out, 32);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Mutating routes need the token when one is configured. The comparison does not stop at the
// first differing byte, so its time does not reveal how much of a guess was right.
void require_token(const Request& request, const Config& config) {
  if (config.token.empty()) return;
  const std::string given = request.header("Authorization").value_or("");
  const std::string expected = "Bearer " + config.token;
  unsigned char diff = given.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    diff |= static_cast<unsigned char>(expected[i] ^ (i < given.size() ? given[i] : 0));
  }
  if (diff != 0) {
    throw ApiError(401, "",
                   given.empty() ? "this request needs 'Authorization: Bearer <token>'"
                                 : "the bearer token is not valid")
        .with_header("WWW-Authenticate", "Bearer realm=\"smcsim\"");
  }
}

void require_json_body(const Request& request) {
  const std::string type = lower(request.header("Content-Type").value_or(""));
  const std::string media = type.substr(0, type.find(';'));
  if (media.find_first_not_of(' ') == std::string::npos ||
      media.substr(0, media.find_last_not_of(' ') + 1) != "application/json") {
    throw ApiError(415, "",
                   "the body must be application/json, got '" +
                       request.header("Content-Type").value_or("no Content-Type") + "'");
  }
}

double progress_of(const JobRecord& r, const JobRunner& runner) {
  if (r.status == kSucceeded) return 1.0;
  if (r.status == kRunning) return runner.progress(r.id).value_or(0.0);
  return 0.0;
}

json optional_json(const std::optional<std::string>& text) {
  return text ? json::parse(*text) : json(nullptr);
}

json job_json(const JobRecord& r, const JobRunner& runner) {
  const std::string self = "/v1/jobs/" + r.id;
  return {
      {"id", r.id},
      {"name", r.name ? json(*r.name) : json(nullptr)},
      {"status", r.status},
      {"spec", json::parse(r.spec)},
      {"created_at", r.created_at},
      {"started_at", r.started_at ? json(*r.started_at) : json(nullptr)},
      {"finished_at", r.finished_at ? json(*r.finished_at) : json(nullptr)},
      {"progress", progress_of(r, runner)},
      {"samples", r.samples},
      {"metrics", optional_json(r.metrics)},
      {"bounds", optional_json(r.bounds)},
      {"error", optional_json(r.error)},
      {"links",
       {{"self", self}, {"trace", self + "/trace"}, {"trace_csv", self + "/trace?format=csv"}}}};
}

bool finished(const JobRecord& r) {
  return r.status != kQueued && r.status != kRunning;
}

Response job_response(int status, const JobRecord& r, const JobRunner& runner) {
  Response response = json_response(status, job_json(r, runner));
  if (!finished(r)) response.set_header("Retry-After", "1");
  return response;
}

// Ids are 32 lowercase hex digits (random, not a sequence): anything else is not looked up.
bool valid_job_id(const std::string& id) {
  return id.size() == 32 && std::all_of(id.begin(), id.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

JobRecord find_job(Services& s, const std::string& id) {
  if (!valid_job_id(id)) {
    throw ApiError(404, "", "no job with id '" + id + "' (ids are 32 hexadecimal digits)");
  }
  std::optional<JobRecord> r = s.store.find(id);
  if (!r) throw ApiError(404, "", "no job with id '" + id + "'");
  return *r;
}

// --- immutable results: ETag and caching ------------------------------------------------------

// A finished job's results never change, so a strong validator can be derived from what was
// asked (path, query, Accept) and the job's identity and finish time, without rendering.
std::string etag_for(const std::vector<const JobRecord*>& jobs, const Request& request) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a, 64 bit
  const auto mix = [&h](std::string_view text) {
    for (const char c : text) {
      h ^= static_cast<unsigned char>(c);
      h *= 1099511628211ull;
    }
    h ^= 0xff;
    h *= 1099511628211ull;
  };
  for (const JobRecord* job : jobs) {
    mix(job->id);
    mix(job->finished_at.value_or(""));
  }
  mix(request.path);
  for (const auto& [name, value] : request.query) {
    mix(name);
    mix(value);
  }
  mix(request.header("Accept").value_or(""));
  // Written in one go: `"\"" + std::string(...)` trips GCC 12's -Wrestrict false positive at -O3.
  char buffer[24];
  std::snprintf(buffer, sizeof buffer, "\"%016llx\"", static_cast<unsigned long long>(h));
  return buffer;
}

// The comma-separated pieces of a header or query value, empty ones included ("a,,b" has 3).
std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> pieces;
  for (std::size_t start = 0; start <= text.size();) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    pieces.push_back(text.substr(start, comma - start));
    start = comma + 1;
  }
  return pieces;
}

bool if_none_match(const Request& request, const std::string& etag) {
  const std::optional<std::string> header = request.header("If-None-Match");
  if (!header) return false;
  for (std::string tag : split_list(*header)) {
    tag.erase(0, tag.find_first_not_of(' '));
    tag.erase(tag.find_last_not_of(' ') + 1);
    if (tag.rfind("W/", 0) == 0) tag.erase(0, 2);  // If-None-Match compares weakly
    if (tag == "*" || tag == etag) return true;
  }
  return false;
}

Response& immutable(Response& r, const std::string& etag) {
  r.set_header("ETag", etag);
  r.set_header("Cache-Control", "public, max-age=31536000, immutable");
  return r;
}

Response not_modified(const std::string& etag) {
  Response r;
  r.status = 304;
  r.content_type.clear();
  return immutable(r, etag);
}

// Serves an immutable result: 304 for a matching If-None-Match, else the body rendered before,
// else `render()` once (a complete response with its ETag headers) kept for the next client.
template <class Render>
Response serve_immutable(Services& s, const Request& request, const std::string& etag,
                         const Render& render) {
  if (if_none_match(request, etag)) return not_modified(etag);
  if (const std::shared_ptr<const Response> cached = s.responses.get(etag)) return *cached;
  Response r = render();
  s.responses.put(etag, r);
  return r;
}

// --- handlers ----------------------------------------------------------------------------------

Response post_job(Services& s, const Request& request) {
  require_token(request, s.config);
  if (s.draining) {
    throw ApiError(503, "", "the server is shutting down and accepts no new jobs")
        .with_header("Retry-After", "5");
  }
  require_json_body(request);
  const std::optional<std::string> key = request.header("Idempotency-Key");
  if (key && (key->empty() || key->size() > kMaxIdempotencyKeyLength)) {
    throw ApiError(400, "", "Idempotency-Key must be 1 to 200 characters");
  }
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
  if (s.runner.queue_depth() >= s.config.queue_limit) {
    throw ApiError(503, "",
                   "the job queue is full (" + std::to_string(s.config.queue_limit) +
                       " queued jobs); retry later")
        .with_header("Retry-After", "5");
  }
  const std::string id = new_job_id();
  const JobRecord record = s.store.insert(id, spec.name, resolved, key, now_rfc3339());
  if (record.id != id) return replay(record);  // a concurrent request with the same key won
  s.runner.submit(id);
  return job_response(202, record, s.runner).set_header("Location", "/v1/jobs/" + id);
}

Response get_job(Services& s, const Request& request) {
  return job_response(200, find_job(s, request.param("id")), s.runner);
}

int parse_limit(const Request& request) {
  const std::optional<std::string> text = request.query_param("limit");
  if (!text) return kDefaultPageSize;
  int limit = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), limit);
  if (ec != std::errc() || end != text->data() + text->size() || limit < 1) {
    throw ApiError(400, "", "limit must be an integer >= 1, got '" + *text + "'",
                   {{"/limit", "must be an integer >= 1"}});
  }
  return std::min(limit, kMaxPageSize);
}

Response list_jobs(Services& s, const Request& request) {
  std::optional<std::string> status = request.query_param("status");
  if (status && *status != kQueued && *status != kRunning && *status != kSucceeded &&
      *status != kFailed && *status != kCanceled) {
    throw ApiError(400, "", "status must be one of queued, running, succeeded, failed, canceled",
                   {{"/status", "unknown status '" + *status + "'"}});
  }
  const int limit = parse_limit(request);
  std::optional<std::int64_t> before;
  if (const std::optional<std::string> cursor = request.query_param("cursor")) {
    std::int64_t seq = 0;
    const auto [end, ec] = std::from_chars(cursor->data(), cursor->data() + cursor->size(), seq);
    if (ec != std::errc() || end != cursor->data() + cursor->size() || seq < 1) {
      throw ApiError(400, "", "cursor is not one this server handed out",
                     {{"/cursor", "invalid cursor '" + *cursor + "'"}});
    }
    before = seq;
  }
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
  find_job(s, id);
  switch (s.runner.cancel(id)) {
    case JobRunner::CancelResult::kCanceledQueued:
      return job_response(200, find_job(s, id), s.runner);
    case JobRunner::CancelResult::kStopping:
      return job_response(202, find_job(s, id), s.runner);
    case JobRunner::CancelResult::kNotActive:
      break;
  }
  if (!s.store.remove(id)) throw ApiError(404, "", "no job with id '" + id + "'");
  Response r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

Response render_trace(Services& s, const std::string& id, const std::vector<std::string>& channels,
                      const std::string& format, const std::string& etag);

Response get_trace(Services& s, const Request& request) {
  const std::string& id = request.param("id");
  const JobRecord job = find_job(s, id);
  if (job.status != kSucceeded) {
    Response r = problem_response(
        409, "", "job " + id + " is " + job.status + ": a trace exists only for succeeded jobs");
    if (!finished(job)) r.set_header("Retry-After", "1");
    return r;
  }
  std::string format = request.query_param("format").value_or("");
  if (format.empty()) {
    format = lower(request.header("Accept").value_or("")).find("text/csv") != std::string::npos
                 ? "csv"
                 : "json";
  }
  if (format != "json" && format != "csv") {
    throw ApiError(400, "", "format must be json or csv, got '" + format + "'",
                   {{"/format", "must be json or csv"}});
  }
  std::vector<std::string> channels;
  if (const std::optional<std::string> list = request.query_param("channels")) {
    for (const std::string& name : split_list(*list)) {
      if (std::find(kChannelNames.begin(), kChannelNames.end(), name) == kChannelNames.end()) {
        std::string known;
        for (const std::string_view n : kChannelNames)
          known += (known.empty() ? "" : ",") + std::string(n);
        throw ApiError(400, "", "unknown channel '" + name + "'; channels are " + known,
                       {{"/channels", "unknown channel '" + name + "'"}});
      }
      if (std::find(channels.begin(), channels.end(), name) == channels.end()) {
        channels.push_back(name);
      }
    }
  }
  const std::string etag = etag_for({&job}, request);
  return serve_immutable(s, request, etag,
                         [&] { return render_trace(s, id, channels, format, etag); });
}

Response render_trace(Services& s, const std::string& id, const std::vector<std::string>& channels,
                      const std::string& format, const std::string& etag) {
  const std::optional<StoredTrace> trace = s.store.trace(id, channels);
  if (!trace) throw ApiError(404, "", "job " + id + " has no stored trace");

  Response r;
  immutable(r, etag);
  std::string& out = r.body;
  const std::size_t n = static_cast<std::size_t>(trace->samples);
  out.reserve(n * trace->channels.size() * 20 + 256);
  if (format == "csv") {
    r.content_type = "text/csv; charset=utf-8";
    r.set_header("Content-Disposition", "inline; filename=\"" + id + ".csv\"");
    for (std::size_t c = 0; c < trace->channels.size(); ++c) {
      out += (c ? "," : "") + trace->channels[c].first;
    }
    out += "\n";
    for (std::size_t k = 0; k < n; ++k) {
      for (std::size_t c = 0; c < trace->channels.size(); ++c) {
        if (c) out += ',';
        out += format_double(trace->channels[c].second[k]);
      }
      out += '\n';
    }
    return r;
  }
  out += "{\"job\":\"" + id + "\",\"samples\":" + std::to_string(n) + ",\"channels\":{";
  for (std::size_t c = 0; c < trace->channels.size(); ++c) {
    out += (c ? ",\"" : "\"") + trace->channels[c].first + "\":[";
    const std::vector<double>& values = trace->channels[c].second;
    for (std::size_t k = 0; k < values.size(); ++k) {
      if (k) out += ',';
      out += format_double(values[k]);
    }
    out += ']';
  }
  out += "}}";
  return r;
}

// --- plots -------------------------------------------------------------------------------------

Trace load_trace(Services& s, const JobRecord& job) {
  std::optional<StoredTrace> stored = s.store.trace(job.id, {});
  if (!stored) throw ApiError(404, "", "job " + job.id + " has no stored trace");
  Trace trace;
  for (std::size_t c = 0; c < kChannelCount; ++c) {
    trace.columns[c] = std::move(stored->channels[c].second);
  }
  return trace;
}

std::string short_number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", v);
  return buffer;
}

// "unit_vector tau0=50 phi=0.1": what tells unnamed jobs apart in a legend.
std::string controller_label(const json& controller) {
  std::string label = controller["type"];
  for (const auto& [key, value] : controller.items()) {
    if (key == "type" || key == "c") continue;
    label += " " + (key == "boundary_layer" ? std::string("phi") : key) + "=";
    if (value.is_array()) {
      label += short_number(value[0].get<double>()) + "," + short_number(value[1].get<double>());
    } else {
      label += short_number(value.get<double>());
    }
  }
  return label;
}

plots::PlotContext plot_context(const JobRecord& job) {
  const json spec_json = json::parse(job.spec);
  const JobSpec spec = parse_job_spec(spec_json);
  const Scenario& sc = spec.scenario;
  plots::PlotContext ctx;
  const json metrics = optional_json(job.metrics);
  const json bounds = optional_json(job.bounds);
  const std::string type = spec_json["controller"]["type"];
  ctx.title = job.name ? *job.name : controller_label(spec_json["controller"]);
  ctx.l1 = sc.robot.l1;
  ctx.l2 = sc.robot.l2;
  const Eigen::Vector2d c = sliding_gains(sc.controller);
  ctx.c = std::array<double, 2>{c[0], c[1]};
  if (sc.torque_limit) {
    ctx.torque_ref = std::array<double, 2>{(*sc.torque_limit)[0], (*sc.torque_limit)[1]};
    ctx.torque_ref_name = "limit";
  } else if (const auto* u = std::get_if<UnitVector>(&sc.controller)) {
    ctx.torque_ref = std::array<double, 2>{u->tau0, u->tau0};
  } else if (const auto* cw = std::get_if<Componentwise>(&sc.controller)) {
    ctx.torque_ref = std::array<double, 2>{cw->tau0[0], cw->tau0[1]};
  }
  ctx.reach_threshold = sc.simulation.reach_threshold;
  if (metrics.is_object()) {
    if (metrics["reaching_time"].is_number())
      ctx.reaching_time = metrics["reaching_time"].get<double>();
    ctx.key_metrics.push_back(type);
    ctx.key_metrics.push_back("rms tip error " +
                              short_number(1e3 * metrics["rms_ee_error"].get<double>()) + " mm");
    ctx.key_metrics.push_back("max |tau| " + short_number(metrics["max_abs_tau"].get<double>()) +
                              " N·m");
    ctx.key_metrics.push_back("torque variation " +
                              short_number(metrics["torque_variation"].get<double>()) + " N·m/s");
  }
  if (bounds.is_object()) {
    ctx.key_metrics.push_back("tau0_min " + short_number(bounds["tau0_min"].get<double>()) +
                              " N·m");
  }
  return ctx;
}

int size_param(const Request& request, const char* name, int fallback) {
  const std::optional<std::string> text = request.query_param(name);
  if (!text) return fallback;
  int v = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
  if (ec != std::errc() || end != text->data() + text->size() || v < plots::kMinSize ||
      v > plots::kMaxSize) {
    throw ApiError(400, "",
                   std::string(name) + " must be an integer in [" +
                       std::to_string(plots::kMinSize) + ", " + std::to_string(plots::kMaxSize) +
                       "] px, got '" + *text + "'",
                   {{std::string("/") + name, "out of range"}});
  }
  return v;
}

std::string list_of(std::span<const std::string_view> names) {
  std::string out;
  for (const std::string_view n : names) out += (out.empty() ? "" : ", ") + std::string(n);
  return out;
}

Response svg_response(std::string body, const std::string& etag) {
  Response r;
  r.content_type = "image/svg+xml";
  r.body = std::move(body);
  return immutable(r, etag);
}

Response get_plot(Services& s, const Request& request) {
  const JobRecord job = find_job(s, request.param("id"));
  std::string kind = request.param("kind");
  const bool svg = kind.size() > 4 && kind.ends_with(".svg");
  if (svg) kind.resize(kind.size() - 4);
  if (!svg || std::find(plots::kPlotKinds.begin(), plots::kPlotKinds.end(), kind) ==
                  plots::kPlotKinds.end()) {
    throw ApiError(404, "",
                   "no plot '" + request.param("kind") + "'; plots are " +
                       list_of(plots::kPlotKinds) + " (as {kind}.svg)");
  }
  if (job.status != kSucceeded) {
    throw ApiError(409, "",
                   "job " + job.id + " is " + job.status + ": plots exist only for succeeded jobs");
  }
  const bool dashboard = kind == "dashboard";
  const int width =
      size_param(request, "width", dashboard ? plots::kDashboardWidth : plots::kDefaultWidth);
  const int height =
      size_param(request, "height", dashboard ? plots::kDashboardHeight : plots::kDefaultHeight);
  const std::string scale = request.query_param("scale").value_or("linear");
  if (scale != "linear" && scale != "log") {
    throw ApiError(400, "", "scale must be linear or log, got '" + scale + "'",
                   {{"/scale", "must be linear or log"}});
  }
  const std::string etag = etag_for({&job}, request);
  return serve_immutable(s, request, etag, [&] {
    const Trace trace = load_trace(s, job);
    return svg_response(
        plots::render_plot(kind, trace, plot_context(job), width, height, scale == "log"), etag);
  });
}

Response get_report(Services& s, const Request& request) {
  const JobRecord job = find_job(s, request.param("id"));
  if (job.status != kSucceeded) {
    throw ApiError(
        409, "",
        "job " + job.id + " is " + job.status + ": a report exists only for succeeded jobs");
  }
  const std::string etag = etag_for({&job}, request);
  return serve_immutable(s, request, etag, [&] {
    Response r;
    r.content_type = "text/html; charset=utf-8";
    r.body = render_report(job, load_trace(s, job), plot_context(job));
    return immutable(r, etag);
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
  for (const std::string& id : ids) {
    jobs.push_back(find_job(s, id));
    if (jobs.back().status != kSucceeded) {
      throw ApiError(
          409, "",
          "job " + id + " is " + jobs.back().status + ": only succeeded jobs can be compared");
    }
  }
  const int width = size_param(request, "width", plots::kDefaultWidth);
  const int height = size_param(request, "height", plots::kDefaultHeight);
  std::vector<const JobRecord*> refs;
  for (const JobRecord& j : jobs) refs.push_back(&j);
  const std::string etag = etag_for(refs, request);
  return serve_immutable(s, request, etag, [&] {
    std::vector<Trace> traces;
    traces.reserve(jobs.size());
    for (const JobRecord& j : jobs) traces.push_back(load_trace(s, j));
    std::vector<plots::CompareItem> items;
    for (std::size_t i = 0; i < jobs.size(); ++i) {
      items.push_back({&traces[i], plot_context(jobs[i])});
    }
    return svg_response(plots::render_compare(kind, items, width, height), etag);
  });
}

Response post_bounds(Services& s, const Request& request) {
  require_json_body(request);
  const BoundsRequest b = parse_bounds_request(parse_body_json(request.body));
  return json_response(200, to_json(s.bounds.get(b.robot, b.trajectory, b.xi)));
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
  router.add("GET", "/v1/jobs", [&s](const Request& r) { return list_jobs(s, r); });
  router.add("GET", "/v1/jobs/{id}", [&s](const Request& r) { return get_job(s, r); });
  router.add("DELETE", "/v1/jobs/{id}", [&s](const Request& r) { return delete_job(s, r); });
  router.add("GET", "/v1/jobs/{id}/trace", [&s](const Request& r) { return get_trace(s, r); });
  router.add("GET", "/v1/jobs/{id}/plots/{kind}",
             [&s](const Request& r) { return get_plot(s, r); });
  router.add("GET", "/v1/jobs/{id}/report", [&s](const Request& r) { return get_report(s, r); });
  router.add("GET", "/v1/plots/compare.svg", [&s](const Request& r) { return get_compare(s, r); });
  router.add("POST", "/v1/bounds", [&s](const Request& r) { return post_bounds(s, r); });
  router.add("GET", "/v1/schemas/{name}", get_schema);
  router.add("GET", "/openapi.json", [](const Request&) {
    Response r;
    r.body = std::string(kOpenApiDocument);
    return r;
  });
  router.add("GET", "/metrics", [&s](const Request&) {
    Response r;
    r.content_type = "text/plain; version=0.0.4; charset=utf-8";
    r.body = s.metrics.render(s.store.count_by_status(), s.runner.queue_depth());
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
