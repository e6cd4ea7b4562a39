#include "jobs/desired_cache.hpp"

#include <exception>

#include "jobs/path_key.hpp"

namespace smcsim::server {

DesiredCache::DesiredCache(std::size_t max_entries, std::size_t max_bytes)
    : max_entries_(max_entries), max_bytes_(max_bytes) {}

std::shared_ptr<const DesiredPath> DesiredCache::get(const Scenario& scenario) {
  scenario.validate();  // InputError before any KinematicsError of the path itself
  const std::int64_t steps = scenario.control_steps();
  std::string key = path_key(scenario.robot, scenario.trajectory);
  append_bits(key, scenario.simulation.control_period);
  append_bits(key, steps);
  const std::size_t bytes = static_cast<std::size_t>(steps + 1) * sizeof(DesiredPath::Sample);
  if (bytes > max_bytes_ || max_entries_ == 0) return nullptr;

  std::promise<std::shared_ptr<const DesiredPath>> promise;
  Shared kept;
  {
    std::lock_guard lock(mutex_);
    if (const auto it = index_.find(key); it != index_.end()) {
      ++hits_;
      entries_.splice(entries_.begin(), entries_, it->second);
      kept = it->second->path;
    } else {
      make_room(bytes);
      entries_.push_front({key, promise.get_future().share(), bytes});
      index_.emplace(key, entries_.begin());
      bytes_ += bytes;
    }
  }
  if (kept.valid()) return kept.get();  // waits while another thread computes it
  try {
    auto path = std::make_shared<const DesiredPath>(precompute_desired_path(scenario));
    promise.set_value(path);
    return path;
  } catch (...) {
    promise.set_exception(std::current_exception());
    std::lock_guard lock(mutex_);
    erase(key);  // not kept: the next get tries again
    throw;
  }
}

void DesiredCache::make_room(std::size_t bytes) {
  while (!entries_.empty() && (entries_.size() >= max_entries_ || bytes_ + bytes > max_bytes_)) {
    bytes_ -= entries_.back().bytes;
    index_.erase(entries_.back().key);
    entries_.pop_back();
  }
}

void DesiredCache::erase(const std::string& key) {
  const auto it = index_.find(key);
  if (it == index_.end()) return;
  bytes_ -= it->second->bytes;
  entries_.erase(it->second);
  index_.erase(it);
}

std::size_t DesiredCache::size() const {
  std::lock_guard lock(mutex_);
  return entries_.size();
}

std::size_t DesiredCache::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}

std::size_t DesiredCache::hits() const {
  std::lock_guard lock(mutex_);
  return hits_;
}

}  // namespace smcsim::server
