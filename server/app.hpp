#pragma once

#include <atomic>
#include <chrono>
#include <memory>

#include "api/router.hpp"
#include "config.hpp"

namespace smcsim::server {

/// The running service: store, worker pool and the routes over them.
class App {
 public:
  explicit App(const Config& config);
  ~App();
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  [[nodiscard]] const Router& router() const { return router_; }

  /// From now on /readyz answers 503 and no new job is accepted; requests in ?wait= answer and
  /// event streams close.
  void begin_drain();
  /// Lets running jobs finish (re-queues those that cannot within kDrainGrace) and stops the
  /// workers. Queued jobs stay queued in the store for the next start.
  void finish_work();

  /// How long a drain waits for running jobs: Docker sends SIGKILL 10 s after SIGTERM.
  static constexpr std::chrono::seconds kDrainGrace{5};

 private:
  struct State;
  std::unique_ptr<State> state_;
  Router router_;
};

}  // namespace smcsim::server
