#pragma once
// What the /v1 handlers share: JSON and problem answers, auth, ids, ETags and the response
// cache for immutable results, query parameters, and the trace and plot answers of one run
// (a job or a sweep point).

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/http_types.hpp"
#include "api/jobs_api.hpp"
#include "api/response_cache.hpp"
#include "plots/plots.hpp"
#include "smcsim/trace.hpp"
#include "store/store.hpp"

namespace smcsim::server {

Response json_response(int status, const nlohmann::json& body);
/// 32 random lowercase hex digits: job and sweep ids (not guessable, not a sequence).
std::string new_id();
/// Ids are 32 lowercase hex digits: anything else is not looked up.
bool valid_job_id(const std::string& id);
std::string lower(std::string s);
/// 401 unless the configured token (if any) is given as a Bearer token; constant time.
void require_token(const Request& request, const Config& config);
/// 415 unless the Content-Type is application/json.
void require_json_body(const Request& request);
nlohmann::json optional_json(const std::optional<std::string>& text);
/// The Idempotency-Key header, 1 to 200 characters (400 otherwise), when given.
std::optional<std::string> idempotency_key(const Request& request);
/// ?limit=, 1..500, default 50.
int parse_limit(const Request& request);

/// The query parameters of every trace route and every job plot route (Router::add).
inline const std::vector<std::string> kTraceQuery = {"format", "channels", "t0", "t1", "every"};
inline const std::vector<std::string> kPlotQuery = {"width", "height", "scale", "t0", "t1"};
/// What GET .../plots/{kind} takes: kPlotQuery, less `scale` for a kind without a log form (so
/// that ?scale= there is refused, and not listed as accepted, like any unknown parameter).
std::span<const std::string> plot_query(const Request& request);
/// The query parameters of every animation route (.../plots/animation.svg).
inline const std::vector<std::string> kAnimationQuery = {"width", "height", "speed"};
/// ?cursor= of a list page (the seq handed out as next_cursor), 400 when not one.
std::optional<std::int64_t> parse_cursor(const Request& request);
/// ?format=json|csv, else csv when Accept asks for text/csv, else json; 400 for others.
std::string csv_or_json(const Request& request);

/// A strong validator of an immutable result: what was asked (path, query, Accept), the
/// identity and finish time of the runs it shows, and the build (version and commit) serving it.
std::string etag_for(const std::vector<const JobRecord*>& jobs, const Request& request);
/// The comma-separated pieces of a header or query value, empty ones included ("a,,b" has 3).
std::vector<std::string> split_list(const std::string& text);
bool if_none_match(const Request& request, const std::string& etag);
/// Sets ETag and a one-year immutable Cache-Control.
Response& immutable(Response& r, const std::string& etag);
/// 304 for a request whose If-None-Match matched `etag` (or its gzip form's tag).
Response not_modified(const Request& request, const std::string& etag);

// Serves an immutable result: 304 for a matching If-None-Match, else the body rendered before,
// else `render()` once (a complete response with its ETag headers) kept for the next client.
template <class Render>
Response serve_immutable(Services& s, const Request& request, const std::string& etag,
                         const Render& render) {
  if (if_none_match(request, etag)) return not_modified(request, etag);
  if (const std::shared_ptr<const Response> cached = s.responses.get(etag)) return *cached;
  Response r = render();
  s.responses.put(etag, r);
  return r;
}

std::string short_number(double v);

/// A run's results cover what it recorded: all of it when it succeeded (true), the samples up
/// to where it stopped when it diverged or was canceled (false: a failed or canceled job with
/// samples), none yet or at all otherwise (nullopt: queued, running, or stopped before its
/// first sample). Trace, plots, report and metrics answer unless nullopt.
std::optional<bool> results_complete(const JobRecord& run);
/// s, the time of a run's last recorded sample, from its resolved spec and sample count
/// (samples at t = k Ts record_every, the last at the duration): where an incomplete run
/// stopped.
double last_sample_time(const nlohmann::json& spec, std::int64_t samples);

/// The plot context (title, geometry, reference lines, key metrics) of a run; the title of an
/// incomplete one says so, and where it stopped.
plots::PlotContext plot_context(const JobRecord& job);
/// ?width= / ?height= within the plot size bounds (at least `min` px).
int size_param(const Request& request, const char* name, int fallback, int min = plots::kMinSize);
/// ?speed= of an animation: simulated seconds per second, in [plots::kMinSpeed,
/// plots::kMaxSpeed], default 1 (real time); 400 naming /speed otherwise.
double speed_param(const Request& request);
/// ?t0= and ?t1= (s): finite numbers, t0 <= t1; 400 naming /t0 or /t1 otherwise.
plots::TimeWindow time_window(const Request& request);
std::string list_of(std::span<const std::string_view> names);
Response svg_response(std::string body, const std::string& etag);

class SampleSource;
/// Opens a run's samples from the start: nullptr when it has none. Called once per pass over
/// the trace, possibly after the handler has returned (a streamed body).
using TraceSourceFactory = std::function<std::unique_ptr<SampleSource>()>;

/// GET .../trace of a run (api/trace_answer.cpp): ?format=json|csv (or Accept), ?channels=,
/// ?t0= and ?t1= (s, a window), ?every=N (decimation); X-Trace-Complete says whether the run
/// ran to its end, the source's provenance (X-Trace-Resimulated ...) where the samples come
/// from. A small answer is built whole and cached; a large one is streamed.
Response trace_answer(Services& s, const Request& request, const JobRecord& run,
                      const TraceSourceFactory& open);
struct TraceProvenance;
/// GET .../plots/{kind}.svg of a finished run: kind, width, height, scale checked; `load()`
/// is called only when the answer is not cached, and says in its argument where the samples
/// come from (the answer's X-Trace-* headers). X-Trace-Complete says whether the run ran to
/// its end (results_complete); 409 for a run with no results.
Response plot_answer(Services& s, const Request& request, const JobRecord& run,
                     const std::function<Trace(TraceProvenance&)>& load);
/// GET .../plots/animation.svg of a finished run (plots/animation.hpp): width, height and
/// speed checked, then as plot_answer.
Response animation_answer(Services& s, const Request& request, const JobRecord& run,
                          const std::function<Trace(TraceProvenance&)>& load);

}  // namespace smcsim::server
