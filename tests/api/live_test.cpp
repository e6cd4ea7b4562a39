// Live progress end to end: GET ...?wait= (long poll) and GET .../events (Server-Sent Events)
// against the real binary, and that 64 of each waiting at once leave other requests answered.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <csignal>
#include <functional>
#include <memory>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Holds a worker for minutes even in a Release build (2e8 RK4 steps), and stops within a
// millisecond of a cancel: unlike kLongJob, its desired path (2e5 states) is computed at once,
// and a cancel is seen every 4 control periods.
constexpr const char* kBlockerJob =
    R"({"name": "blocker", "simulation": {"duration": 200, "substeps": 1000, "record_every": 1000}})";

// A request sent on its own connection whose answer is read later.
class PendingRequest {
 public:
  PendingRequest(int port, const std::string& target) : fd_(connect_loopback(port)) {
    const std::string request = "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" +
                                std::to_string(port) + "\r\nConnection: close\r\n\r\n";
    EXPECT_EQ(::send(fd_, request.data(), request.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(request.size()));
  }
  ~PendingRequest() { ::close(fd_); }
  PendingRequest(const PendingRequest&) = delete;
  PendingRequest& operator=(const PendingRequest&) = delete;

  /// True when the server has sent something (or closed): the request no longer waits.
  [[nodiscard]] bool answered() const {
    pollfd p{fd_, POLLIN, 0};
    return ::poll(&p, 1, 0) > 0;
  }
  /// Reads the answer until the server closes; nullopt when it has not by `deadline`.
  std::optional<HttpResponse> finish(Clock::time_point deadline) {
    return read_some(deadline) ? std::optional<HttpResponse>(parse_response(raw_)) : std::nullopt;
  }

 protected:
  // Appends what arrives until `until(raw_)` holds or the server closes (true) or `deadline`
  // passes (false).
  bool read_some(Clock::time_point deadline,
                 const std::function<bool(const std::string&)>& until = {}) {
    char buffer[16384];
    while (!until || !until(raw_)) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline -
                                                                              Clock::now());
      if (left.count() <= 0) return false;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
      const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
      if (n <= 0) {
        closed_ = true;
        return true;
      }
      raw_.append(buffer, static_cast<std::size_t>(n));
    }
    return true;
  }

  int fd_;
  std::string raw_;
  bool closed_ = false;
};

// A client that keeps its connection open between requests (HTTP/1.1 keep-alive).
class KeptAlive {
 public:
  explicit KeptAlive(int port) : port_(port), fd_(connect_loopback(port)) {}
  ~KeptAlive() { ::close(fd_); }
  KeptAlive(const KeptAlive&) = delete;
  KeptAlive& operator=(const KeptAlive&) = delete;

  /// Sends a GET and reads its answer (headers and Content-Length body); nullopt when the
  /// server closed the connection or did not answer by `deadline`.
  std::optional<HttpResponse> get(const std::string& target, Clock::time_point deadline) {
    const std::string request = "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" +
                                std::to_string(port_) + "\r\n\r\n";
    if (::send(fd_, request.data(), request.size(), MSG_NOSIGNAL) !=
        static_cast<ssize_t>(request.size())) {
      return std::nullopt;
    }
    std::string raw;
    char buffer[16384];
    while (true) {
      const std::size_t end = raw.find("\r\n\r\n");
      if (end != std::string::npos) {
        const HttpResponse head = parse_response(raw.substr(0, end + 4));
        const std::string length = head.header("content-length");
        if (!length.empty() && raw.size() >= end + 4 + std::stoul(length)) {
          return parse_response(raw);
        }
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return std::nullopt;
      const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
      if (n <= 0) return std::nullopt;  // closed by the server
      raw.append(buffer, static_cast<std::size_t>(n));
    }
  }

 private:
  int port_;
  int fd_;
};

struct Event {
  std::string name;
  json data;
};

// GET .../events read event by event as the chunks arrive.
class EventReader : public PendingRequest {
 public:
  EventReader(int port, const std::string& target) : PendingRequest(port, target) {}

  /// The status line and headers, once they are in (nullopt past the deadline).
  std::optional<HttpResponse> head(Clock::time_point deadline) {
    if (!read_some(deadline, [](const std::string& r) { return r.find("\r\n\r\n") != r.npos; }))
      return std::nullopt;
    const std::size_t end = raw_.find("\r\n\r\n");
    if (end == std::string::npos) return std::nullopt;
    HttpResponse r = parse_response(raw_.substr(0, end + 4));
    raw_.erase(0, end + 4);
    chunked_ = lower(r.header("transfer-encoding")) == "chunked";
    return r;
  }

  /// The next event; nullopt once the stream has ended (ended() then) or past the deadline.
  std::optional<Event> next(Clock::time_point deadline) {
    while (true) {
      decode();
      const std::size_t end = body_.find("\n\n");
      if (end != std::string::npos) {
        const std::string block = body_.substr(0, end);
        body_.erase(0, end + 2);
        Event e;
        std::string data;
        std::size_t at = 0;
        while (at <= block.size()) {
          std::size_t eol = block.find('\n', at);
          if (eol == std::string::npos) eol = block.size();
          const std::string line = block.substr(at, eol - at);
          if (line.starts_with("event: ")) e.name = line.substr(7);
          if (line.starts_with("data: ")) data += line.substr(6);
          at = eol + 1;
        }
        if (e.name.empty()) continue;  // retry: or a keep-alive comment
        e.data = json::parse(data);
        return e;
      }
      if (ended_) return std::nullopt;
      const std::size_t before = raw_.size();
      if (!read_some(deadline, [before](const std::string& r) { return r.size() > before; }))
        return std::nullopt;
      if (closed_ && raw_.size() == before) ended_ = true;
    }
  }
  /// The server ended the body (the last chunk) or closed the connection.
  [[nodiscard]] bool ended() const { return ended_; }

 private:
  static std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
  }
  // Moves the complete chunks of raw_ into body_.
  void decode() {
    if (!chunked_) {
      body_ += raw_;
      raw_.clear();
      return;
    }
    while (true) {
      const std::size_t eol = raw_.find("\r\n");
      if (eol == std::string::npos) return;
      const std::size_t size = std::stoul(raw_.substr(0, eol), nullptr, 16);
      if (size == 0) {
        ended_ = true;
        raw_.clear();
        return;
      }
      if (raw_.size() < eol + 2 + size + 2) return;
      body_ += raw_.substr(eol + 2, size);
      raw_.erase(0, eol + 2 + size + 2);
    }
  }

  bool chunked_ = false;
  bool ended_ = false;
  std::string body_;
};

// Every event until the stream ends (fails the test past the deadline).
std::vector<Event> read_all(EventReader& reader, Clock::time_point deadline) {
  std::vector<Event> events;
  while (std::optional<Event> e = reader.next(deadline)) events.push_back(std::move(*e));
  EXPECT_TRUE(reader.ended()) << "the stream did not end within the deadline";
  return events;
}

// A gauge of /metrics.
long gauge(int port, const std::string& name) {
  const HttpResponse r = http(port, "GET", "/metrics");
  const std::regex line("(^|\n)" + name + " ([0-9]+)\n");
  std::smatch m;
  return std::regex_search(r.body, m, line) ? std::stol(m[2].str()) : -1;
}

Clock::time_point in(std::chrono::seconds s) {
  return Clock::now() + s;
}

bool is_final(const json& j) {
  const std::string s = j.value("status", "");
  return s == "succeeded" || s == "failed" || s == "canceled";
}

class LiveApi : public ::testing::Test {
 protected:
  // One worker: a long job holds it, so what is submitted next stays queued until it is
  // canceled (the tests decide when things start, not the machine's speed).
  void SetUp() override {
    server_ = std::make_unique<ServerProcess>(
        std::vector<std::string>{"--db", dir_.path() + "/smcsim.db", "--workers", "1"});
  }
  int port() const { return server_->port(); }

  // A job running that holds the only worker until cancel().
  std::string hold_the_worker() {
    const std::string id = submit(port(), kBlockerJob);
    EXPECT_EQ(wait_for(port(), id, {"running"})["status"], "running");
    return id;
  }
  void cancel(const std::string& id) {
    const int status = http(port(), "DELETE", "/v1/jobs/" + id).status;
    EXPECT_TRUE(status == 200 || status == 202) << status;
  }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(LiveApi, WaitAnswersOnceTheJobHasFinished) {
  const std::string blocker = hold_the_worker();
  const std::string id = submit(port(), kQuickJob);
  PendingRequest waiting(port(), "/v1/jobs/" + id + "?wait=60");
  // It waits while the job is queued: a plain GET meanwhile says queued, and the waiter is
  // counted.
  ASSERT_TRUE(wait_until([&] { return gauge(port(), "smcsim_waiting_requests") == 1; }));
  EXPECT_EQ(get_job(port(), id)["status"], "queued");
  EXPECT_FALSE(waiting.answered());
  cancel(blocker);
  const std::optional<HttpResponse> r = waiting.finish(in(std::chrono::seconds(60)));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json job = body_json(*r);
  EXPECT_EQ(job["status"], "succeeded");
  EXPECT_TRUE(job["metrics"].is_object());
  EXPECT_EQ(r->header("retry-after"), "");
  EXPECT_EQ(gauge(port(), "smcsim_waiting_requests"), 0);
  // A finished job answers ?wait= at once.
  EXPECT_EQ(body_json(http(port(), "GET", "/v1/jobs/" + id + "?wait=60"))["status"], "succeeded");
}

TEST_F(LiveApi, WaitAnswersWithTheCurrentStateAfterItsSeconds) {
  const std::string blocker = hold_the_worker();
  const auto start = Clock::now();
  const HttpResponse r = http(port(), "GET", "/v1/jobs/" + blocker + "?wait=1");
  EXPECT_GE(Clock::now() - start, std::chrono::seconds(1));  // the server waited its second
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(body_json(r)["status"], "running");
  EXPECT_EQ(r.header("retry-after"), "1");
  cancel(blocker);
}

TEST_F(LiveApi, WaitIsAnIntegerFromOneToSixtySeconds) {
  const std::string id = submit(port(), kQuickJob);
  for (const char* bad : {"0", "61", "1.5", "x", "", "-1", "1e1"}) {
    for (const std::string& path : {"/v1/jobs/" + id, std::string("/v1/sweeps/") + id}) {
      const HttpResponse r = http(port(), "GET", path + "?wait=" + bad);
      EXPECT_EQ(r.status, 400) << path << " wait=" << bad;
      EXPECT_EQ(body_json(r)["errors"][0]["path"], "/wait") << r.body;
    }
  }
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/events?wait=1").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + std::string(32, '0') + "?wait=1").status, 404);
}

TEST_F(LiveApi, JobEventsSendTheStateThenTheEndWithMetrics) {
  const std::string blocker = hold_the_worker();
  const std::string id = submit(port(), kQuickJob);
  EventReader reader(port(), "/v1/jobs/" + id + "/events");
  const std::optional<HttpResponse> head = reader.head(in(std::chrono::seconds(30)));
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_EQ(head->header("content-type"), "text/event-stream");
  EXPECT_EQ(head->header("cache-control"), "no-cache");
  const std::optional<Event> first = reader.next(in(std::chrono::seconds(30)));
  ASSERT_TRUE(first);
  EXPECT_EQ(first->name, "state");
  EXPECT_EQ(first->data["id"], id);
  EXPECT_EQ(first->data["status"], "queued");
  cancel(blocker);
  const std::vector<Event> rest = read_all(reader, in(std::chrono::seconds(60)));
  ASSERT_FALSE(rest.empty());
  for (std::size_t i = 0; i + 1 < rest.size(); ++i) {
    EXPECT_TRUE(rest[i].name == "status" || rest[i].name == "progress") << rest[i].name;
    EXPECT_FALSE(is_final(rest[i].data)) << rest[i].data.dump();
  }
  EXPECT_EQ(rest.back().name, "end");
  EXPECT_EQ(rest.back().data["status"], "succeeded");
  EXPECT_TRUE(rest.back().data["metrics"].is_object());
  EXPECT_EQ(rest.back().data["progress"], 1.0);

  // The stream of a finished job: its state, then its end.
  EventReader again(port(), "/v1/jobs/" + id + "/events");
  ASSERT_TRUE(again.head(in(std::chrono::seconds(30))));
  const std::vector<Event> both = read_all(again, in(std::chrono::seconds(30)));
  ASSERT_EQ(both.size(), 2u);
  EXPECT_EQ(both[0].name, "state");
  EXPECT_EQ(both[1].name, "end");
  EXPECT_EQ(both[1].data, both[0].data);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + std::string(32, '0') + "/events").status, 404);
}

TEST_F(LiveApi, JobEventsReportProgressAndTheCancelation) {
  // The blocker, not a job of seconds: since the sanitizer builds compile at -O1, a 20 s job
  // could end between the second progress event and the cancel (CI, stop 23).
  const std::string id = submit(port(), kBlockerJob);
  EventReader reader(port(), "/v1/jobs/" + id + "/events");
  ASSERT_TRUE(reader.head(in(std::chrono::seconds(30))));
  std::vector<double> progress;
  const Clock::time_point deadline = in(std::chrono::seconds(120));
  std::optional<Event> e;
  while (progress.size() < 2 && (e = reader.next(deadline)) && e->name != "end") {
    if (e->name == "progress") {
      EXPECT_EQ(e->data["id"], id);
      EXPECT_EQ(e->data["status"], "running");
      EXPECT_FALSE(e->data.contains("spec"));  // a progress event is small
      progress.push_back(e->data["progress"].get<double>());
    }
  }
  ASSERT_EQ(progress.size(), 2u) << "no progress events before the end";
  EXPECT_LT(progress[0], progress[1]);
  cancel(id);
  const std::vector<Event> rest = read_all(reader, in(std::chrono::seconds(60)));
  ASSERT_FALSE(rest.empty());
  EXPECT_EQ(rest.back().name, "end");
  EXPECT_EQ(rest.back().data["status"], "canceled");
}

TEST_F(LiveApi, SweepEventsFollowThePointsAtMostTenEventsASecond) {
  const std::string blocker = hold_the_worker();
  // 24 points of ~50 ms each: about 50 changes (each point claimed and finished).
  const std::string id = submit_sweep(port(), R"({"mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller/tau0": {"from": 20, "to": 250, "steps": 24}}})");
  const auto asked = Clock::now();  // before the server can have sent anything
  EventReader reader(port(), "/v1/sweeps/" + id + "/events");
  ASSERT_TRUE(reader.head(in(std::chrono::seconds(30))));
  const std::optional<Event> first = reader.next(in(std::chrono::seconds(30)));
  ASSERT_TRUE(first);
  EXPECT_EQ(first->name, "state");
  EXPECT_EQ(first->data["status"], "queued");
  cancel(blocker);
  const std::vector<Event> rest = read_all(reader, in(std::chrono::seconds(120)));
  const double seconds = std::chrono::duration<double>(Clock::now() - asked).count();
  ASSERT_FALSE(rest.empty());
  if (rest.size() > 1) {  // not all in one gap (a fast build): queued -> running first
    EXPECT_EQ(rest.front().name, "status");
    EXPECT_EQ(rest.front().data["status"], "running");
  }
  std::int64_t done = -1;
  for (std::size_t i = 1; i + 1 < rest.size(); ++i) {
    EXPECT_EQ(rest[i].name, "progress");
    EXPECT_TRUE(rest[i].data["counts"].is_object());
    const std::int64_t now = rest[i].data["progress"]["done"];
    EXPECT_GE(now, done);  // never backwards
    done = now;
  }
  EXPECT_EQ(rest.back().name, "end");
  EXPECT_EQ(rest.back().data["status"], "succeeded");
  EXPECT_EQ(rest.back().data["counts"]["succeeded"], 24);
  // The server leaves 100 ms between two events, the first after `state` included: the n-th
  // event after `state` leaves n * 100 ms after the stream opened, which was after `asked`.
  EXPECT_LE(static_cast<double>(rest.size()), seconds / 0.1) << seconds << " s";
}

// 64 requests in ?wait= and 64 event streams at once, all on a job that does not finish: plain
// requests are still answered while every one of them waits, and one more of either is
// refused with 503 rather than queued behind them.
TEST_F(LiveApi, SixtyFourWaitersAndStreamsDoNotStarveOtherRequests) {
  const std::string blocker = hold_the_worker();
  const std::string target = "/v1/jobs/" + blocker;
  std::vector<std::unique_ptr<PendingRequest>> waiters;
  std::vector<std::unique_ptr<EventReader>> streams;
  for (int i = 0; i < 64; ++i) {
    waiters.push_back(std::make_unique<PendingRequest>(port(), target + "?wait=60"));
    streams.push_back(std::make_unique<EventReader>(port(), target + "/events"));
  }
  ASSERT_TRUE(wait_until([&] {
    return gauge(port(), "smcsim_waiting_requests") == 64 &&
           gauge(port(), "smcsim_event_streams") == 64;
  })) << gauge(port(), "smcsim_waiting_requests") << " waiting, "
      << gauge(port(), "smcsim_event_streams") << " streams";
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(http(port(), "GET", target).status, 200);
    EXPECT_EQ(http(port(), "GET", "/healthz").status, 200);
    EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=5").status, 200);
  }
  const HttpResponse no_room = http(port(), "GET", target + "?wait=60");
  EXPECT_EQ(no_room.status, 503) << no_room.body;
  EXPECT_EQ(no_room.header("retry-after"), "1");
  const HttpResponse no_stream = http(port(), "GET", target + "/events");
  EXPECT_EQ(no_stream.status, 503) << no_stream.body;
  EXPECT_FALSE(no_stream.header("retry-after").empty());
  // All of them still wait: every plain request above was answered meanwhile.
  EXPECT_EQ(gauge(port(), "smcsim_waiting_requests"), 64);
  for (const auto& w : waiters) EXPECT_FALSE(w->answered());
  for (const auto& s : streams) {
    ASSERT_TRUE(s->head(in(std::chrono::seconds(30))));
    const std::optional<Event> e = s->next(in(std::chrono::seconds(30)));
    ASSERT_TRUE(e);
    EXPECT_EQ(e->name, "state");
  }

  cancel(blocker);
  const Clock::time_point deadline = in(std::chrono::seconds(60));
  for (const auto& w : waiters) {
    const std::optional<HttpResponse> r = w->finish(deadline);
    ASSERT_TRUE(r);
    EXPECT_EQ(body_json(*r)["status"], "canceled");
  }
  for (const auto& s : streams) {
    const std::vector<Event> rest = read_all(*s, deadline);
    ASSERT_FALSE(rest.empty());
    EXPECT_EQ(rest.back().name, "end");
    EXPECT_EQ(rest.back().data["status"], "canceled");
  }
  EXPECT_TRUE(wait_until([&] {
    return gauge(port(), "smcsim_waiting_requests") == 0 &&
           gauge(port(), "smcsim_event_streams") == 0;
  }));
}

// Clients that keep their connections open after their answers (64 waiters answered at once,
// then idle for the 5 s keep-alive timeout) do not hold the 8 connections the server works on
// at a time: a new client is answered while every one of them is still open. Were it queued
// behind them, it would be answered only once the server had closed one of them (5 s after
// its last answer), and the last loop would find that connection closed.
TEST_F(LiveApi, KeptAliveConnectionsDoNotHoldTheServersPlaces) {
  const std::string blocker = hold_the_worker();
  const std::string target = "/v1/jobs/" + blocker;
  std::vector<std::unique_ptr<KeptAlive>> clients;
  for (int i = 0; i < 16; ++i) {
    clients.push_back(std::make_unique<KeptAlive>(port()));
    const std::optional<HttpResponse> r =
        clients.back()->get("/healthz", in(std::chrono::seconds(4)));
    ASSERT_TRUE(r) << "client " << i;
    EXPECT_EQ(r->status, 200);
  }
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=5").status, 200);
  for (auto& c : clients) {
    const std::optional<HttpResponse> r = c->get("/healthz", in(std::chrono::seconds(4)));
    ASSERT_TRUE(r) << "a kept-alive connection was closed: the new client waited for it";
    EXPECT_EQ(r->status, 200);
  }
  // The same after a wait: 16 ?wait= on the running job, answered together by its cancel.
  std::vector<std::unique_ptr<PendingRequest>> waiting;
  for (int i = 0; i < 16; ++i) {
    waiting.push_back(std::make_unique<PendingRequest>(port(), target + "?wait=60"));
  }
  ASSERT_TRUE(wait_until([&] { return gauge(port(), "smcsim_waiting_requests") == 16; }));
  std::vector<std::optional<HttpResponse>> answers(clients.size());
  std::vector<std::thread> askers;
  for (std::size_t i = 0; i < clients.size(); ++i) {
    askers.emplace_back([&, i] {
      answers[i] = clients[i]->get(target + "?wait=60", in(std::chrono::seconds(60)));
    });
  }
  ASSERT_TRUE(wait_until([&] { return gauge(port(), "smcsim_waiting_requests") == 32; }));
  cancel(blocker);
  for (std::thread& t : askers) t.join();
  for (const auto& a : answers) {
    ASSERT_TRUE(a);
    EXPECT_EQ(body_json(*a)["status"], "canceled");
  }
  for (const auto& w : waiting) EXPECT_TRUE(w->finish(in(std::chrono::seconds(30))));
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=5").status, 200);
  for (auto& c : clients) {
    const std::optional<HttpResponse> r = c->get("/healthz", in(std::chrono::seconds(4)));
    ASSERT_TRUE(r) << "a kept-alive connection was closed: the new client waited for it";
  }
}

TEST_F(LiveApi, ADrainingServerAnswersItsWaitersAndClosesItsStreams) {
  const std::string blocker = hold_the_worker();
  PendingRequest waiting(port(), "/v1/jobs/" + blocker + "?wait=60");
  EventReader stream(port(), "/v1/jobs/" + blocker + "/events");
  ASSERT_TRUE(wait_until([&] {
    return gauge(port(), "smcsim_waiting_requests") == 1 &&
           gauge(port(), "smcsim_event_streams") == 1;
  }));
  ::kill(server_->pid(), SIGTERM);
  // Well before the 60 s of the wait: at the start of the drain, not at its end.
  const std::optional<HttpResponse> r = waiting.finish(in(std::chrono::seconds(20)));
  ASSERT_TRUE(r) << "the waiter was not answered while the server drained";
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_json(*r)["status"], "running");
  ASSERT_TRUE(stream.head(in(std::chrono::seconds(20))));
  const std::vector<Event> events = read_all(stream, in(std::chrono::seconds(20)));
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front().name, "state");
  EXPECT_NE(events.back().name, "end");  // the job did not end: the stream closed
  // The drain waits up to 5 s for the running job; canceled (requests are still served while
  // it drains), it ends at once.
  cancel(blocker);
  EXPECT_EQ(server_->stop(SIGTERM), 0);
}

}  // namespace
}  // namespace smcsim::testing
