#include "app.hpp"

#include <filesystem>

#include "api/api_common.hpp"
#include "api/compression.hpp"
#include "api/jobs_api.hpp"
#include "api/sweeps_api.hpp"
#include "api/resimulation_cache.hpp"
#include "api/response_cache.hpp"
#include "api/trace_source.hpp"
#include "jobs/bounds_cache.hpp"
#include "jobs/change_feed.hpp"
#include "jobs/job_runner.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "store/store.hpp"

namespace smcsim::server {

// Declaration order is destruction order in reverse: the runner stops before the store closes.
struct App::State {
  explicit State(const Config& c)
      : config(c),
        store(open_store(prepare(c.db), {c.max_db_mb << 20, retention_bytes(c),
                                         std::chrono::milliseconds(c.lease_ms)})),
        runner(*store, metrics, bounds, c.workers),
        waiters(c.max_waiters),
        streams(c.max_event_streams),
        services{config,   *store,          runner,  metrics, bounds, responses, verdicts,
                 draining, runner.changes(), waiters, streams, resimulated} {}

  static std::optional<std::int64_t> retention_bytes(const Config& c) {
    if (!c.trace_retention_mb) return std::nullopt;
    return static_cast<std::int64_t>(*c.trace_retention_mb << 20);
  }

  static const std::string& prepare(const std::string& db) {
    if (is_postgres_url(db)) return db;
    const std::filesystem::path path(db);
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
    return db;
  }

  Config config;
  std::atomic<bool> draining{false};
  Metrics metrics;
  BoundsCache bounds;
  ResponseCache responses{ResponseCache::kDefaultBytes};
  TraceVerdicts verdicts;
  std::unique_ptr<Store> store;
  JobRunner runner;
  Slots waiters;
  Slots streams;
  ResimulationCache resimulated{ResimulationCache::kDefaultBytes,
                                ResimulationCache::kDefaultRunning};
  Services services;
};

App::App(const Config& config) : state_(std::make_unique<State>(config)) {
  router_.set_logger(log_line);
  router_.set_observer([this](const std::string& method, const std::string& route, int status) {
    state_->metrics.observe_http(method, route, status);
  });
  router_.set_encoder([this](const std::optional<std::string>& accept_encoding, Response r) {
    return ResponseEncoder(state_->responses).encode(accept_encoding, std::move(r));
  });
  // --token-reads: the token on every route but the probes an orchestrator calls unauthenticated.
  if (config.token_reads) {
    router_.set_guard([&config = state_->config](const Request& request) {
      if (request.path == "/healthz" || request.path == "/livez" || request.path == "/readyz") {
        return;
      }
      require_token(request, config);
    });
  }
  add_routes(router_, state_->services);
  add_sweep_routes(router_, state_->services);
}

App::~App() = default;

void App::begin_drain() {
  state_->draining = true;
  state_->runner.changes().close();  // waiting requests answer, event streams close
}

void App::finish_work() {
  state_->runner.stop(kDrainGrace);
}

}  // namespace smcsim::server
