#include "jobs/bounds_cache.hpp"

#include <cstring>
#include <variant>

namespace smcsim::server {
namespace {

// The exact bit patterns of every input: equal keys mean bit-identical bounds.
template <class T>
void append_bits(std::string& key, const T& value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  key.append(bytes, sizeof(T));
}

std::string key_of(const ArmModel& r, const Trajectory& trajectory, double xi) {
  std::string key;
  for (const double v : {r.m1, r.m2, r.l1, r.l2, r.friction[0], r.friction[1], xi}) {
    append_bits(key, v);
  }
  key += static_cast<char>(trajectory.index());
  std::visit(
      [&key](const auto& path) {
        using Path = std::decay_t<decltype(path)>;
        if constexpr (std::is_same_v<Path, Circle>) {
          for (const double v : {path.center[0], path.center[1], path.radius, path.period}) {
            append_bits(key, v);
          }
        } else {
          for (const double v :
               {path.start[0], path.start[1], path.end[0], path.end[1], path.duration}) {
            append_bits(key, v);
          }
        }
        key += static_cast<char>(path.elbow);
      },
      trajectory);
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
