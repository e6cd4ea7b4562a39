#pragma once
// Live progress of a job or sweep without polling: GET ...?wait=S answers once the resource is
// finished (or after S seconds), GET .../events streams its changes as Server-Sent Events.
// Both sleep on the runner's ChangeFeed (jobs/change_feed.hpp), each in an HTTP thread of its
// own: their number is bounded (--max-waiters, --max-event-streams, 503 beyond) and the HTTP
// pool has that many threads more than the ones that serve everything else
// (http/http_server.cpp), so waiting clients never starve other requests.

#include <chrono>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "api/http_types.hpp"
#include "api/jobs_api.hpp"

namespace smcsim::server {

/// Longest ?wait=, s.
inline constexpr int kMaxWaitSeconds = 60;
/// At least this long between two events of a stream (at most 10 a second): changes meanwhile
/// are folded into the next event.
inline constexpr std::chrono::milliseconds kEventGap{100};
/// A comment line after this long without an event, so that proxies keep the connection and
/// a client that went away is noticed (its write fails).
inline constexpr std::chrono::seconds kHeartbeat{15};
/// How often a wait or a stream reads the state even when this process heard of no change: a
/// job or sweep run by another node of a cluster changes without notifying this one.
inline constexpr std::chrono::seconds kRecheck{1};

/// ?wait=S: nullopt when absent; 400 naming /wait unless an integer from 1 to 60.
std::optional<std::chrono::seconds> wait_param(const Request& request);

/// The ?wait= of GET /v1/jobs/{id} and /v1/sweeps/{id}: calls `poll()` (which reads the
/// resource, throws its 404, and returns whether it is finished) once without ?wait=, and with
/// it again after each change of `id` until it returns true or S seconds have passed (or the
/// server drains). 503 with Retry-After when --max-waiters requests wait already (a finished
/// resource never waits, so never gets it).
void wait_for(Services& s, const Request& request, const std::string& id,
              const std::function<bool()>& poll);

/// GET /v1/jobs/{id}/events and /v1/sweeps/{id}/events: `read()` gives the resource as its GET
/// answers it, or throws ApiError 404 once it does not exist (on the first call: the answer's
/// status). The stream sends `state` (the resource) at once, then `status` (the resource)
/// when the status changes, `progress` ({id, status, progress[, counts]}) when only the
/// progress does, and `end` (the resource, with its metrics or result) once it is finished,
/// then closes; never two events within kEventGap. It closes without `end` when the resource
/// is deleted or the server drains. 503 with Retry-After past --max-event-streams.
Response event_stream(Services& s, const std::string& id, std::function<nlohmann::json()> read);

/// One Server-Sent Event: "event: NAME\ndata: JSON\n\n" (the JSON on one line).
std::string sse_event(const std::string& name, const nlohmann::json& data);

}  // namespace smcsim::server
