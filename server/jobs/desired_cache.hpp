#pragma once
// The desired states of a run depend on the nominal arm, the trajectory, Ts and the number of
// control periods only, and cost about 0.1 µs a period to compute (0.5 ms of the paper
// scenario's run): the points of a sweep that vary the controller, the payload or the
// disturbance share one computation, read-only.

#include <cstddef>
#include <future>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim::server {

class DesiredCache {
 public:
  /// Paths kept at most, and their bytes at most (a path is 64 bytes a control period: the
  /// paper scenario's 320 kB, 64 MiB holds one of a million periods).
  static constexpr std::size_t kMaxEntries = 8;
  static constexpr std::size_t kMaxBytes = std::size_t{64} << 20;

  explicit DesiredCache(std::size_t max_entries = kMaxEntries, std::size_t max_bytes = kMaxBytes);

  /// Validates the scenario (InputError, as simulate() would), then gives the path matching it
  /// (smcsim::matches) for simulate(scenario, hook, path.get()): the one computed before for
  /// the same nominal robot, trajectory, control_period and control_steps() (bit for bit),
  /// else a new one. Thread-safe: one thread computes a new path, outside the lock, while
  /// others asking for it wait; other keys are served meanwhile. Least recently used paths
  /// are dropped past max_entries or max_bytes (a holder keeps its own alive). For a path
  /// larger than max_bytes it returns nullptr without computing anything: simulate() then
  /// computes the states in the run, as without a cache, rather than holding them all at once.
  std::shared_ptr<const DesiredPath> get(const Scenario& scenario);

  [[nodiscard]] std::size_t size() const;   ///< paths kept
  [[nodiscard]] std::size_t bytes() const;  ///< their bytes
  [[nodiscard]] std::size_t hits() const;   ///< gets served by a kept path

 private:
  using Shared = std::shared_future<std::shared_ptr<const DesiredPath>>;
  struct Entry {
    std::string key;
    Shared path;
    std::size_t bytes;
  };
  // Under mutex_: drops least recently used entries until `bytes` more fit.
  void make_room(std::size_t bytes);
  void erase(const std::string& key);  // under mutex_

  const std::size_t max_entries_;
  const std::size_t max_bytes_;
  mutable std::mutex mutex_;
  std::list<Entry> entries_;  ///< most recently used first
  std::map<std::string, std::list<Entry>::iterator> index_;
  std::size_t bytes_ = 0;
  std::size_t hits_ = 0;
};

}  // namespace smcsim::server
