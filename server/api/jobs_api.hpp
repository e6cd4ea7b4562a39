#pragma once
// The /v1 routes: plain functions of a Request over the services, testable without a socket.

#include <atomic>
#include <string>

#include "api/router.hpp"
#include "config.hpp"

namespace smcsim::server {

class Store;
class JobRunner;
class Metrics;
class BoundsCache;
class ResponseCache;
class TraceVerdicts;
class ChangeFeed;
class Slots;
class ResimulationCache;

/// What the handlers work on. Owned by App; the handlers hold references.
struct Services {
  const Config& config;
  Store& store;
  JobRunner& runner;
  Metrics& metrics;
  BoundsCache& bounds;
  ResponseCache& responses;  ///< rendered immutable results
  TraceVerdicts& verdicts;   ///< which stored traces decode in this build
  const std::atomic<bool>& draining;
  ChangeFeed& changes;  ///< what ?wait= and /events sleep on (the runner's)
  Slots& waiters;       ///< requests in ?wait= (--max-waiters)
  Slots& streams;       ///< open /events streams (--max-event-streams)
  ResimulationCache& resimulated;  ///< sweep points' traces simulated again, the last kept
};

/// Registers /v1/jobs..., /v1/bounds, /v1/schemas/{name}, /openapi.json, /metrics,
/// /livez, /readyz and /healthz.
void add_routes(Router& router, Services& services);

/// Shortest text that reads back as the same double ("0.1", "1e-07"); "null" for non-finite.
std::string format_double(double value);

}  // namespace smcsim::server
