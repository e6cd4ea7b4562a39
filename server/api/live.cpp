#include "api/live.hpp"

#include <charconv>
#include <memory>
#include <thread>
#include <utility>

#include "api/problem.hpp"
#include "http/lifo_pool.hpp"
#include "jobs/change_feed.hpp"
#include "store/store.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;
using Clock = ChangeFeed::Clock;

bool is_finished(const json& body) {
  const std::string status = body.at("status").get<std::string>();
  return status != kQueued && status != kRunning;
}

// What a progress event carries: enough to draw a progress bar, not the whole resource.
json progress_of(const json& body) {
  json out = {{"id", body.at("id")}, {"status", body.at("status")}, {"progress", body.at("progress")}};
  if (const auto it = body.find("counts"); it != body.end()) out["counts"] = *it;
  return out;
}

// The state of one open stream, between the calls httplib makes for its next piece.
class EventStream {
 public:
  EventStream(Services& s, ChangeFeed::Watch watch, Slots::Slot slot,
              std::function<json()> read, std::uint64_t seen, json first)
      : s_(s),
        watch_(std::move(watch)),
        slot_(std::move(slot)),
        read_(std::move(read)),
        seen_(seen),
        last_(std::move(first)) {}

  // The next piece of the body; false once it is the last. Blocks until there is something to
  // send: a change, or a heartbeat.
  bool next(std::string& out) {
    if (!started_) {
      started_ = true;
      sent_at_ = Clock::now();
      out = "retry: 2000\n\n" + sse_event("state", last_);
      if (!is_finished(last_)) return true;
      out += sse_event("end", last_);
      return false;
    }
    while (true) {
      {
        // Between events the connection is no longer one of those the HTTP pool serves at a
        // time (http/lifo_pool.hpp).
        const LifoPool::Waiting waiting;
        // Pacing: changes within the gap are read together afterwards (the version has moved).
        std::this_thread::sleep_until(sent_at_ + kEventGap);
        if (s_.changes.closed()) return false;
        // Woken by a change here, or after kRecheck to read what another node changed.
        if (watch_.wait(seen_, Clock::now() + kRecheck)) seen_ = watch_.version();
      }
      if (s_.changes.closed()) return false;
      json now;
      try {
        now = read_();
      } catch (const ApiError& e) {
        if (e.status() == 404) return false;  // deleted meanwhile
        throw;
      }
      const bool status_changed = now.at("status") != last_.at("status");
      const bool progressed = progress_of(now) != progress_of(last_);
      last_ = std::move(now);
      if (is_finished(last_)) {
        out = sse_event("end", last_);
        return false;
      }
      if (!status_changed && !progressed) {
        // Nothing this stream shows: a comment now and then keeps proxies from closing it.
        if (Clock::now() < sent_at_ + kHeartbeat) continue;
        out = ": keep-alive\n\n";
        sent_at_ = Clock::now();
        return true;
      }
      out = sse_event(status_changed ? "status" : "progress",
                      status_changed ? last_ : progress_of(last_));
      sent_at_ = Clock::now();
      return true;
    }
  }

 private:
  Services& s_;
  ChangeFeed::Watch watch_;
  Slots::Slot slot_;  // held while the stream is open
  std::function<json()> read_;
  std::uint64_t seen_;
  json last_;
  bool started_ = false;
  Clock::time_point sent_at_;
};

}  // namespace

std::optional<std::chrono::seconds> wait_param(const Request& request) {
  const std::optional<std::string> text = request.query_param("wait");
  if (!text) return std::nullopt;
  int seconds = 0;
  const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), seconds);
  if (ec != std::errc() || end != text->data() + text->size() || seconds < 1 ||
      seconds > kMaxWaitSeconds) {
    throw ApiError(400, "",
                   "wait must be an integer number of seconds from 1 to " +
                       std::to_string(kMaxWaitSeconds) + ", got '" + *text + "'",
                   {{"/wait", "must be an integer from 1 to " + std::to_string(kMaxWaitSeconds)}});
  }
  return std::chrono::seconds(seconds);
}

void wait_for(Services& s, const Request& request, const std::string& id,
              const std::function<bool()>& poll) {
  const std::optional<std::chrono::seconds> wait = wait_param(request);
  if (!wait) {
    poll();
    return;
  }
  const Clock::time_point deadline = Clock::now() + *wait;
  // Before the first read: a change stored after it moves the version past `seen`.
  const ChangeFeed::Watch watch = s.changes.watch(id);
  std::uint64_t seen = watch.version();
  if (poll()) return;
  const std::optional<Slots::Slot> slot = s.waiters.take();
  if (!slot) {
    throw ApiError(503, "",
                   std::to_string(s.waiters.limit()) +
                       " requests wait already (--max-waiters); retry, or poll without wait")
        .with_header("Retry-After", "1");
  }
  // Woken by a change here, or every kRecheck to read what another node of a cluster changed.
  while (!s.changes.closed() && Clock::now() < deadline) {
    {
      const LifoPool::Waiting waiting;  // lets the HTTP pool serve another connection meanwhile
      if (watch.wait(seen, std::min(deadline, Clock::now() + kRecheck))) seen = watch.version();
    }
    if (s.changes.closed()) break;
    if (poll()) return;
  }
  poll();  // the state at the deadline (or as the server drains)
}

Response event_stream(Services& s, const std::string& id, std::function<json()> read) {
  ChangeFeed::Watch watch = s.changes.watch(id);
  const std::uint64_t seen = watch.version();
  json first = read();
  std::optional<Slots::Slot> slot = s.streams.take();
  if (!slot) {
    throw ApiError(503, "",
                   std::to_string(s.streams.limit()) +
                       " event streams are open already (--max-event-streams); retry later, or "
                       "GET with ?wait=")
        .with_header("Retry-After", "5");
  }
  auto stream = std::make_shared<EventStream>(s, std::move(watch), std::move(*slot),
                                              std::move(read), seen, std::move(first));
  Response r;
  r.content_type = "text/event-stream";
  r.set_header("Cache-Control", "no-cache");
  // nginx would otherwise buffer the stream (docker/nginx.conf proxies /v1 as it is).
  r.set_header("X-Accel-Buffering", "no");
  r.stream = [stream](std::string& out) { return stream->next(out); };
  return r;
}

std::string sse_event(const std::string& name, const json& data) {
  // dump() escapes the control characters, so the data is one line.
  return "event: " + name + "\ndata: " + data.dump() + "\n\n";
}

}  // namespace smcsim::server
