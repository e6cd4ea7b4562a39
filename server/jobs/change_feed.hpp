#pragma once
// What wakes the HTTP requests that wait on a job or sweep (?wait=, /events): the runner says
// when one changed, a waiter sleeps on a condition variable until then or its deadline. No
// waiter polls the database.

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

namespace smcsim::server {

class ChangeFeed {
  struct Entry;

 public:
  using Clock = std::chrono::steady_clock;

  /// A waiter's registration for one id, from watch() to its destruction. Take it before
  /// reading the state it waits to see change: a change stored after the read is then never
  /// missed (its version is newer than the one read with the state).
  class Watch {
   public:
    Watch(Watch&& other) noexcept;
    Watch& operator=(Watch&&) = delete;
    Watch(const Watch&) = delete;
    Watch& operator=(const Watch&) = delete;
    ~Watch();

    /// Counts the changes notified for the id since the first watch of it began.
    [[nodiscard]] std::uint64_t version() const;
    /// Blocks until the version is not `seen`, the feed is closed, or `deadline`; true when the
    /// version moved on (also when closed meanwhile: the caller reads the state anyway).
    bool wait(std::uint64_t seen, Clock::time_point deadline) const;

   private:
    friend class ChangeFeed;
    Watch(ChangeFeed& feed, std::string id, std::shared_ptr<Entry> entry)
        : feed_(&feed), id_(std::move(id)), entry_(std::move(entry)) {}
    ChangeFeed* feed_;
    std::string id_;
    std::shared_ptr<Entry> entry_;
  };

  [[nodiscard]] Watch watch(const std::string& id);
  /// The job or sweep `id` changed (status, progress, a point finished): call after the change
  /// is stored. Cheap when nobody watches it (one map look-up), so it may be called often.
  void notify(const std::string& id);
  /// The server drains: every wait, present and future, returns at once.
  void close();
  [[nodiscard]] bool closed() const;

 private:
  struct Entry {
    std::size_t watchers = 0;
    std::uint64_t version = 0;
    std::condition_variable changed;
  };
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Entry>> entries_;  ///< the ids watched now
  bool closed_ = false;
};

/// A bound on concurrent holders (the --max-waiters and --max-event-streams limits): take()
/// gives a slot while fewer than `limit` are held, nullopt beyond; a slot is given back when
/// destroyed.
class Slots {
 public:
  explicit Slots(std::size_t limit) : limit_(limit) {}
  Slots(const Slots&) = delete;
  Slots& operator=(const Slots&) = delete;

  class Slot {
   public:
    Slot(Slot&& other) noexcept : slots_(std::exchange(other.slots_, nullptr)) {}
    Slot& operator=(Slot&&) = delete;
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
    ~Slot();

   private:
    friend class Slots;
    explicit Slot(Slots& slots) : slots_(&slots) {}
    Slots* slots_;
  };

  [[nodiscard]] std::optional<Slot> take();
  [[nodiscard]] std::size_t limit() const { return limit_; }
  [[nodiscard]] std::size_t held() const;

 private:
  const std::size_t limit_;
  mutable std::mutex mutex_;
  std::size_t held_ = 0;
};

}  // namespace smcsim::server
