#include "jobs/bounds_cache.hpp"

#include "jobs/path_key.hpp"

namespace smcsim::server {
namespace {

std::string key_of(const ArmModel& robot, const Trajectory& trajectory, double xi) {
  std::string key = path_key(robot, trajectory);
  append_bits(key, xi);
  return key;
}

}  // namespace

Bounds BoundsCache::get(const ArmModel& robot, const Trajectory& trajectory, double xi) {
  const std::string key = key_of(robot, trajectory, xi);
  {
    std::lock_guard lock(mutex_);
    if (const auto it = entries_.find(key); it != entries_.end()) {
      ++hits_;
      return it->second;
    }
  }
  const Bounds bounds = compute_bounds(robot, trajectory, xi);  // throws InputError as before
  std::lock_guard lock(mutex_);
  if (entries_.size() >= kCapacity) entries_.clear();
  entries_.emplace(key, bounds);
  return bounds;
}

std::size_t BoundsCache::hits() const {
  std::lock_guard lock(mutex_);
  return hits_;
}

}  // namespace smcsim::server
