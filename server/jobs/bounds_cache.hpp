#pragma once
// Bounds depend on the nominal arm and the trajectory only, and cost ~20000 desired-state
// evaluations (about 3 ms): jobs and sweeps that vary the controller share them.

#include <cstddef>
#include <map>
#include <mutex>
#include <string>

#include "smcsim/bounds.hpp"

namespace smcsim::server {

class BoundsCache {
 public:
  /// Most entries kept; when full the cache starts over (entries are cheap to recompute).
  static constexpr std::size_t kCapacity = 512;

  /// compute_bounds(robot, trajectory, xi), from the cache when the same arm and trajectory
  /// were seen before. Thread-safe; computes outside the lock.
  Bounds get(const ArmModel& robot, const Trajectory& trajectory, double xi = 0.0);

  [[nodiscard]] std::size_t hits() const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, Bounds> entries_;
  std::size_t hits_ = 0;
};

}  // namespace smcsim::server
