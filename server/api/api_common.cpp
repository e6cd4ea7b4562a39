#include "api/api_common.hpp"

#include "api/compression.hpp"
#include "api/router.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <mutex>
#include <random>

#include "api/problem.hpp"
#include "api/trace_source.hpp"
#include "build_info.hpp"
#include "jobs/job_spec.hpp"
#include "plots/animation.hpp"
#include "smcsim/chattering.hpp"
#include "smcsim/controllers.hpp"

namespace smcsim::server {

using nlohmann::json;

namespace {

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 500;

}  // namespace

Response json_response(int status, const json& body) {
  Response r;
  r.status = status;
  r.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

std::string new_id() {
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

json optional_json(const std::optional<std::string>& text) {
  return text ? json::parse(*text) : json(nullptr);
}

// Ids are 32 lowercase hex digits (random, not a sequence): anything else is not looked up.
bool valid_job_id(const std::string& id) {
  return id.size() == 32 && std::all_of(id.begin(), id.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

// --- immutable results: ETag and caching ------------------------------------------------------

// A finished job's results never change, so a strong validator can be derived from what was
// asked (path, query, Accept) and the job's identity and finish time, without rendering. The
// build is part of it: another version renders the same job differently (a CSV header with
// units, a plot), and a cache holding the old answer for a year must not validate it.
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
  mix(software_version());
  mix(software_commit());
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

namespace {

// The entity tags of If-None-Match, W/ dropped (it compares weakly).
std::vector<std::string> none_match_tags(const Request& request) {
  const std::optional<std::string> header = request.header("If-None-Match");
  if (!header) return {};
  std::vector<std::string> tags;
  for (std::string tag : split_list(*header)) {
    tag.erase(0, tag.find_first_not_of(' '));
    tag.erase(tag.find_last_not_of(' ') + 1);
    if (tag.rfind("W/", 0) == 0) tag.erase(0, 2);
    tags.push_back(std::move(tag));
  }
  return tags;
}

}  // namespace

bool if_none_match(const Request& request, const std::string& etag) {
  for (const std::string& tag : none_match_tags(request)) {
    // The gzip form's tag validates too (api/compression.hpp): same content, other encoding.
    if (tag == "*" || tag == etag || tag == gzip_etag(etag)) return true;
  }
  return false;
}

Response& immutable(Response& r, const std::string& etag) {
  r.set_header("ETag", etag);
  r.set_header("Cache-Control", "public, max-age=31536000, immutable");
  return r;
}

Response not_modified(const Request& request, const std::string& etag) {
  // A 304 carries the ETag and Vary of the 200 it stands for (RFC 9110 15.4.5), and a cache
  // refreshes the stored response whose validator it names (RFC 9111 4.3.4): name the form the
  // client holds, the gzip one when it holds that (and, holding both, when it accepts gzip).
  const std::vector<std::string> tags = none_match_tags(request);
  const std::string gz = gzip_etag(etag);
  const bool holds_gz = std::find(tags.begin(), tags.end(), gz) != tags.end();
  const bool holds_identity = std::find(tags.begin(), tags.end(), etag) != tags.end();
  const std::optional<std::string> accept_encoding = request.header("Accept-Encoding");
  const bool wants_gz = accept_encoding && accepts_gzip(*accept_encoding);
  Response r;
  r.status = 304;
  r.content_type.clear();
  r.set_header("Vary", "Accept-Encoding");  // every immutable answer is compressible
  return immutable(r, holds_gz && (wants_gz || !holds_identity) ? gz : etag);
}

int parse_limit(const Request& request) {
  const std::optional<std::string> text = request.query_param("limit");
  if (!text) return kDefaultPageSize;
  int limit = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), limit);
  // Refused rather than clamped past the maximum: a client that asked for 1,000 and got 500
  // would take the short page for the end of the list.
  if (ec != std::errc() || end != text->data() + text->size() || limit < 1 ||
      limit > kMaxPageSize) {
    throw ApiError(400, "", "limit must be an integer from 1 to 500, got '" + *text + "'",
                   {{"/limit", "must be an integer from 1 to 500"}});
  }
  return limit;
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

std::optional<bool> results_complete(const JobRecord& run) {
  if (run.status == kSucceeded) return true;
  if ((run.status == kFailed || run.status == kCanceled) && run.samples > 0) return false;
  return std::nullopt;
}

double last_sample_time(const json& spec, std::int64_t samples) {
  const json& sim = spec.at("simulation");
  const double duration = sim.at("duration").get<double>();
  if (samples <= 0) return 0.0;
  const double every = sim.at("record_every").get<double>();
  const double ts = sim.at("control_period").get<double>();
  return std::min(duration, static_cast<double>(samples - 1) * every * ts);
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
  // A picture saved from a run that stopped early says so itself, not only in a header.
  if (results_complete(job) == false) {
    ctx.title += " (incomplete: " + job.status +
                 " at t = " + short_number(last_sample_time(spec_json, job.samples)) + " s)";
  }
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
  ctx.chattering_cutoff = sc.simulation.chattering_cutoff;
  const ChatteringPrediction predicted = predict_chattering(sc);
  for (std::size_t j = 0; j < 2; ++j) {
    if (predicted.joints[j]) ctx.predicted_frequency[j] = predicted.joints[j]->frequency;
  }
  if (metrics.is_object()) {
    if (metrics["reaching_time"].is_number())
      ctx.reaching_time = metrics["reaching_time"].get<double>();
    // Metrics stored before the chattering measures existed have no such key.
    if (const auto it = metrics.find("chattering_frequency");
        it != metrics.end() && it->is_number()) {
      ctx.chattering_frequency = it->get<double>();
    }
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

int size_param(const Request& request, const char* name, int fallback, int min) {
  const std::optional<std::string> text = request.query_param(name);
  if (!text) return fallback;
  int v = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
  if (ec != std::errc() || end != text->data() + text->size() || v < min || v > plots::kMaxSize) {
    throw ApiError(400, "",
                   std::string(name) + " must be an integer in [" + std::to_string(min) + ", " +
                       std::to_string(plots::kMaxSize) + "] px, got '" + *text + "'",
                   {{std::string("/") + name, "out of range"}});
  }
  return v;
}

namespace {

std::optional<double> time_param(const Request& request, const char* name) {
  const std::optional<std::string> text = request.query_param(name);
  if (!text) return std::nullopt;
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
  if (text->empty() || ec != std::errc() || end != text->data() + text->size() ||
      !std::isfinite(v)) {
    throw ApiError(400, "",
                   std::string(name) + " must be a finite number of seconds, got '" + *text + "'",
                   {{std::string("/") + name, "not a finite number"}});
  }
  return v;
}

}  // namespace

plots::TimeWindow time_window(const Request& request) {
  plots::TimeWindow w{time_param(request, "t0"), time_param(request, "t1")};
  if (w.t0 && w.t1 && *w.t0 > *w.t1) {
    throw ApiError(400, "", "t0 must not be after t1", {{"/t0", "after t1"}, {"/t1", "before t0"}});
  }
  return w;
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

std::optional<std::string> idempotency_key(const Request& request) {
  constexpr std::size_t kMaxLength = 200;
  std::optional<std::string> key = request.header("Idempotency-Key");
  if (key && (key->empty() || key->size() > kMaxLength)) {
    throw ApiError(400, "", "Idempotency-Key must be 1 to 200 characters");
  }
  return key;
}

std::string csv_or_json(const Request& request) {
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
  return format;
}

std::optional<std::int64_t> parse_cursor(const Request& request) {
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
  return before;
}

namespace {

// Whether the run's results are complete; 409 when it has none to plot (Retry-After while it
// may still get them).
bool plottable(const JobRecord& job) {
  const std::optional<bool> complete = results_complete(job);
  if (complete) return *complete;
  const bool waiting = job.status == kQueued || job.status == kRunning;
  ApiError e(409, "",
             job.id + " is " + job.status +
                 (waiting ? ": plots exist once it has finished"
                          : ": it stopped before its first sample, there is nothing to plot"));
  if (waiting) e.with_header("Retry-After", "1");
  throw e;
}

}  // namespace

double speed_param(const Request& request) {
  const std::optional<std::string> text = request.query_param("speed");
  if (!text) return 1.0;
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
  if (text->empty() || ec != std::errc() || end != text->data() + text->size() ||
      !(v >= plots::kMinSpeed && v <= plots::kMaxSpeed)) {
    throw ApiError(400, "",
                   "speed must be a number in [" + short_number(plots::kMinSpeed) + ", " +
                       short_number(plots::kMaxSpeed) +
                       "] (simulated seconds per second; 1 is real time), got '" + *text + "'",
                   {{"/speed", "not a number in [" + short_number(plots::kMinSpeed) + ", " +
                                   short_number(plots::kMaxSpeed) + "]"}});
  }
  return v;
}

namespace {

// The plot a {kind} path parameter names ("errors.svg" -> "errors"), or nullopt for none.
std::optional<std::string> plot_kind(const Request& request) {
  std::string kind = request.param("kind");
  if (kind.size() <= 4 || !kind.ends_with(".svg")) return std::nullopt;
  kind.resize(kind.size() - 4);
  if (std::find(plots::kPlotKinds.begin(), plots::kPlotKinds.end(), kind) ==
      plots::kPlotKinds.end()) {
    return std::nullopt;
  }
  return kind;
}

}  // namespace

std::span<const std::string> plot_query(const Request& request) {
  static const std::vector<std::string> kLinearOnly = [] {
    std::vector<std::string> names = kPlotQuery;
    std::erase(names, "scale");
    return names;
  }();
  const std::optional<std::string> kind = plot_kind(request);
  // An unknown plot takes the whole list: it is answered 404 whatever its query.
  if (!kind || std::find(plots::kLogScaleKinds.begin(), plots::kLogScaleKinds.end(), *kind) !=
                   plots::kLogScaleKinds.end()) {
    return kPlotQuery;
  }
  return kLinearOnly;
}

Response plot_answer(Services& s, const Request& request, const JobRecord& run,
                     const std::function<Trace(TraceProvenance&)>& load) {
  const JobRecord& job = run;
  const std::optional<std::string> found = plot_kind(request);
  if (!found) {
    throw ApiError(404, "",
                   "no plot '" + request.param("kind") + "'; plots are " +
                       list_of(plots::kPlotKinds) + " (as {kind}.svg), and animation.svg");
  }
  const std::string& kind = *found;
  const bool dashboard = kind == "dashboard";
  // The dashboard's six panels need room: each at least 300 x 272 px.
  const int width =
      size_param(request, "width", dashboard ? plots::kDashboardWidth : plots::kDefaultWidth,
                 dashboard ? plots::kDashboardMinWidth : plots::kMinSize);
  const int height =
      size_param(request, "height", dashboard ? plots::kDashboardHeight : plots::kDefaultHeight,
                 dashboard ? plots::kDashboardMinHeight : plots::kMinSize);
  const plots::TimeWindow window = time_window(request);
  const std::string scale = request.query_param("scale").value_or("linear");
  if (scale != "linear" && scale != "log") {
    throw ApiError(400, "", "scale must be linear or log, got '" + scale + "'",
                   {{"/scale", "must be linear or log"}});
  }
  // After the query's checks: a bad parameter is 400 whether or not the run has finished.
  const bool complete = plottable(job);
  const std::string etag = etag_for({&job}, request);
  return serve_immutable(s, request, etag, [&] {
    TraceProvenance provenance;
    const Trace trace = load(provenance);
    Response r = svg_response(
        plots::render_plot(kind, trace, plot_context(job), width, height, scale == "log", window),
        etag);
    r.set_header("X-Trace-Complete", complete ? "true" : "false");
    provenance.apply(r);
    return r;
  });
}

Response animation_answer(Services& s, const Request& request, const JobRecord& run,
                          const std::function<Trace(TraceProvenance&)>& load) {
  const bool complete = plottable(run);
  const int width = size_param(request, "width", plots::kAnimationWidth);
  const int height = size_param(request, "height", plots::kAnimationHeight);
  const double speed = speed_param(request);
  const std::string etag = etag_for({&run}, request);
  return serve_immutable(s, request, etag, [&] {
    TraceProvenance provenance;
    const Trace trace = load(provenance);
    Response r =
        svg_response(plots::render_animation(trace, plot_context(run), width, height, speed), etag);
    r.set_header("X-Trace-Complete", complete ? "true" : "false");
    provenance.apply(r);
    return r;
  });
}

}  // namespace smcsim::server
