#include "jobs/change_feed.hpp"

#include <utility>

namespace smcsim::server {

ChangeFeed::Watch ChangeFeed::watch(const std::string& id) {
  std::lock_guard lock(mutex_);
  std::shared_ptr<Entry>& entry = entries_[id];
  if (!entry) entry = std::make_shared<Entry>();
  ++entry->watchers;
  return Watch(*this, id, entry);
}

ChangeFeed::Watch::Watch(Watch&& other) noexcept
    : feed_(std::exchange(other.feed_, nullptr)),
      id_(std::move(other.id_)),
      entry_(std::move(other.entry_)) {}

ChangeFeed::Watch::~Watch() {
  if (feed_ == nullptr) return;
  std::lock_guard lock(feed_->mutex_);
  if (--entry_->watchers == 0) feed_->entries_.erase(id_);
}

std::uint64_t ChangeFeed::Watch::version() const {
  std::lock_guard lock(feed_->mutex_);
  return entry_->version;
}

bool ChangeFeed::Watch::wait(std::uint64_t seen, Clock::time_point deadline) const {
  std::unique_lock lock(feed_->mutex_);
  return entry_->changed.wait_until(lock, deadline, [&] {
    return entry_->version != seen || feed_->closed_;
  });
}

void ChangeFeed::notify(const std::string& id) {
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(id);
  if (it == entries_.end()) return;
  ++it->second->version;
  it->second->changed.notify_all();
}

void ChangeFeed::close() {
  std::lock_guard lock(mutex_);
  closed_ = true;
  for (auto& [id, entry] : entries_) entry->changed.notify_all();
}

bool ChangeFeed::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
}

std::optional<Slots::Slot> Slots::take() {
  std::lock_guard lock(mutex_);
  if (held_ >= limit_) return std::nullopt;
  ++held_;
  return Slot(*this);
}

std::size_t Slots::held() const {
  std::lock_guard lock(mutex_);
  return held_;
}

Slots::Slot::~Slot() {
  if (slots_ == nullptr) return;
  std::lock_guard lock(slots_->mutex_);
  --slots_->held_;
}

}  // namespace smcsim::server
