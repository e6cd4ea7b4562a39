// Faults of the PostgreSQL store (issue 16) that stop the database itself, and of a cluster of
// smcsim nodes on one database (PostgresCluster.*: a node killed, a node stalled past its
// lease, nodes racing): each test has a PostgreSQL cluster of its own (tests/pg/pg_cluster.sh),
// not the Pg.* runs' shared one.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <mutex>
#include <random>
#include <set>
#include <csignal>
#include <thread>

#include "api_util.hpp"
#include "harness.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

// A cluster in a directory of its own under /tmp (the postgres user must reach it), removed
// with the test.
class OwnCluster {
 public:
  OwnCluster() {
    std::random_device seed;
    dir_ = "/tmp/smcsim-pgfault-" + std::to_string(seed()) + std::to_string(seed());
    if (script("start " + dir_ + " 5432") != 0) throw std::runtime_error("cluster start failed");
    const std::string create = "/usr/bin/psql -X -q -h " + dir_ +
                               " -p 5432 -U postgres -d postgres -c 'CREATE DATABASE faults'";
    if (std::system(create.c_str()) != 0) throw std::runtime_error("CREATE DATABASE failed");
  }
  ~OwnCluster() { script("stop " + dir_); }
  OwnCluster(const OwnCluster&) = delete;
  OwnCluster& operator=(const OwnCluster&) = delete;

  [[nodiscard]] const std::string& dir() const { return dir_; }
  [[nodiscard]] std::string url() const {
    return "postgresql:///faults?host=" + dir_ + "&port=5432&user=postgres";
  }
  static int script(const std::string& args) {
    return std::system((std::string(SMCSIM_PG_SCRIPT) + " " + args + " > /dev/null").c_str());
  }
  void pause() const { ASSERT_EQ(script("pause " + dir_), 0); }
  void resume() const { ASSERT_EQ(script("resume " + dir_), 0); }

 private:
  std::string dir_;
};

int readyz(int port) { return http(port, "GET", "/readyz").status; }

TEST(PostgresFaults, ADatabaseStoppedAndStartedUnderLoadLosesNoAcceptedJob) {
  OwnCluster cluster;
  // Two nodes of one worker each, posted to in turn: both report not-ready while the database
  // is down, and both resume.
  ServerProcess first({"--db", cluster.url(), "--workers", "1"});
  ServerProcess second({"--db", cluster.url(), "--workers", "1"});
  const std::vector<int> ports{first.port(), second.port()};
  for (const int port : ports) ASSERT_EQ(readyz(port), 200);

  // One client posting jobs throughout: each answer is a 202 (recorded) or, while the database
  // is down, a 503 with Retry-After; nothing else.
  std::mutex mutex;
  std::vector<std::string> accepted;
  std::atomic<int> refused{0};
  std::atomic<bool> done{false};
  std::vector<std::string> unexpected;
  std::thread poster([&] {
    for (int i = 0; i < 400 && !done; ++i) {
      const HttpResponse r = post_job(ports[static_cast<std::size_t>(i % 2)], kQuickJob);
      std::lock_guard lock(mutex);
      if (r.status == 202) {
        accepted.push_back(body_json(r)["id"]);
      } else if (r.status == 503 && r.header("retry-after") == "1") {
        ++refused;
      } else {
        unexpected.push_back(std::to_string(r.status) + " " + r.body);
      }
    }
  });
  const auto accepted_count = [&] {
    std::lock_guard lock(mutex);
    return accepted.size();
  };
  // Down with jobs queued and running, up again while the client still posts.
  ASSERT_TRUE(wait_until([&] { return accepted_count() >= 40; }));
  cluster.pause();
  for (const int port : ports) {
    EXPECT_TRUE(wait_until([&] { return readyz(port) == 503; }, std::chrono::seconds(30)))
        << "/readyz of the node on port " << port << " did not report the database gone";
  }
  EXPECT_TRUE(wait_until([&] { return refused >= 2; }, std::chrono::seconds(60)))
      << "no POST was refused while the database was down";
  const std::size_t before_resume = accepted_count();
  cluster.resume();
  for (const int port : ports) {
    EXPECT_TRUE(wait_until([&] { return readyz(port) == 200; }, std::chrono::seconds(60)))
        << "/readyz of the node on port " << port << " did not recover";
  }
  EXPECT_TRUE(wait_until([&] { return accepted_count() >= before_resume + 40; }))
      << "POSTs were not accepted again after the database came back";
  done = true;
  poster.join();
  EXPECT_THAT(unexpected, ::testing::IsEmpty());

  // Every accepted job ran, once: none lost, none left running.
  const std::set<std::string> ids(accepted.begin(), accepted.end());
  EXPECT_EQ(ids.size(), accepted.size());
  for (const std::string& id : ids) {
    const json job = wait_for(first.port(), id);
    EXPECT_EQ(job["status"], "succeeded") << id << " " << job.dump();
  }
  for (const char* left : {"queued", "running"}) {
    const json page = body_json(http(first.port(), "GET", std::string("/v1/jobs?status=") + left));
    EXPECT_TRUE(page["jobs"].empty()) << left << ": " << page.dump();
  }
  EXPECT_NE(first.log().find("store"), std::string::npos)
      << "the outage left no trace in the log";
}

// --- many nodes on one database ---------------------------------------------------------------

// Runs `sql` in the cluster's database with psql and returns its one value.
std::string psql_value(const std::string& dir, const std::string& sql) {
  const std::string command = "/usr/bin/psql -X -q -t -A -h " + dir +
                              " -p 5432 -U postgres -d faults -c \"" + sql + "\"";
  std::string out;
  if (FILE* pipe = ::popen(command.c_str(), "r")) {
    char buffer[256];
    while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) out += buffer;
    ::pclose(pipe);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

// The value of metric line `name` (exactly, labels included) in a node's /metrics, or -1.
long metric(int port, const std::string& name) {
  const HttpResponse r = http(port, "GET", "/metrics");
  const std::size_t at = r.body.find("\n" + name + " ");
  if (at == std::string::npos) return -1;
  return std::stol(r.body.substr(at + name.size() + 2));
}

// Two nodes, each one worker, leases of a second: a stalled or killed node's work is taken over
// within about a second.
std::vector<std::string> node_args(const std::string& url) {
  return {"--db", url, "--workers", "1", "--lease-ms", "1000", "--queue-limit", "10000"};
}

// Seconds under the -O1 sanitizers: 5e6 RK4 steps (50,000 control periods of 100 substeps, at
// the 0.75-1.2 us a step measured in the ASan build). The 40,000 periods of 4 substeps it was
// could end at 0.3-1.3 s, before the node that was to take it over had started.
const char* const kSecondsJob = R"({"name": "seconds", "trajectory": {"period": 2},
    "simulation": {"duration": 50, "substeps": 100, "record_every": 100}})";

TEST(PostgresCluster, OneOfThreeNodesKilledLosesNoJobOrPointAndStoresEachOnce) {
  OwnCluster cluster;
  std::vector<std::unique_ptr<ServerProcess>> nodes;
  for (int i = 0; i < 3; ++i) nodes.push_back(std::make_unique<ServerProcess>(node_args(cluster.url())));
  // A 2,000-point grid (40 x 50) and 500 jobs, posted round-robin over the three nodes; each
  // 100 control periods (the numbers are the issue's; the runs are short for CI's time).
  const std::string sweep = submit_sweep(nodes[1]->port(), R"({"mode": "grid", "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.1}}, "vary": {
      "/controller/tau0": {"from": 10, "to": 400, "steps": 40, "scale": "log"},
      "/controller/boundary_layer": {"from": 0, "to": 0.5, "steps": 50}}})");
  std::vector<std::string> jobs;
  for (int i = 0; i < 500; ++i) {
    jobs.push_back(submit(nodes[static_cast<std::size_t>(i % 3)]->port(),
                          R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.1}})"));
  }
  const int port = nodes[0]->port();
  // kill -9 of node 2 once every node is busy and a good part is done.
  ASSERT_TRUE(wait_until([&] {
    const json s = get_sweep(port, sweep);
    return s.is_object() && s["counts"].value("succeeded", 0) >= 200;
  }, std::chrono::seconds(120)));
  ASSERT_EQ(nodes[2]->stop(SIGKILL), 128 + SIGKILL);
  const json done = wait_for_sweep(port, sweep, std::chrono::seconds(300));
  ASSERT_EQ(done["status"], "succeeded") << done.dump();
  EXPECT_EQ(done["counts"]["succeeded"], 2000) << done.dump();
  for (const std::string& id : jobs) {
    const json job = wait_for(port, id, {"succeeded", "failed", "canceled"},
                              std::chrono::seconds(300));
    EXPECT_EQ(job["status"], "succeeded") << id << " " << job.dump();
  }
  // Exactly one stored result each: no row left running or queued, and every point's and
  // job's stored result is that of the claim that was current (what was attempted twice was
  // taken back from the killed node).
  const std::string dir = cluster.url().substr(cluster.url().find("host=") + 5,
                                               cluster.url().find("&port") -
                                                   cluster.url().find("host=") - 5);
  EXPECT_EQ(psql_value(dir, "SELECT COUNT(*) FROM jobs WHERE status <> 'succeeded'"), "0");
  EXPECT_EQ(psql_value(dir, "SELECT COUNT(*) FROM jobs"), "500");
  EXPECT_EQ(psql_value(dir, "SELECT COUNT(*) FROM sweep_points WHERE status <> 'succeeded'"), "0");
  EXPECT_EQ(psql_value(dir, "SELECT COUNT(*) FROM traces"), "500");
  const std::string again = psql_value(
      dir, "SELECT (SELECT COUNT(*) FROM jobs WHERE attempt > 1) + "
           "(SELECT COUNT(*) FROM sweep_points WHERE attempt > 1)");
  std::cout << "[ cluster  ] jobs and points attempted twice (taken back from the killed node): "
            << again << "\n";
  EXPECT_GE(std::stoi(again), 1) << "the killed node held nothing";
  for (int i : {0, 1}) {
    EXPECT_EQ(metric(nodes[static_cast<std::size_t>(i)]->port(),
                     "smcsim_results_refused_total{kind=\"job\"}"), 0);
  }
}

TEST(PostgresCluster, ANodeStalledPastItsLeaseIsOverruledByTheNodeThatTookOver) {
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  const std::string id = submit(a.port(), kSecondsJob);
  ASSERT_EQ(wait_for(a.port(), id, {"running"})["status"], "running");
  ServerProcess b(node_args(cluster.url()));
  ASSERT_EQ(::kill(a.pid(), SIGSTOP), 0);
  // Still a's when it stalled: otherwise there is nothing to take over.
  ASSERT_EQ(get_job(b.port(), id)["status"], "running");
  // b takes it over once a's lease has run out, and stores it.
  const json taken = wait_for(b.port(), id, {"succeeded", "failed", "canceled"},
                              std::chrono::seconds(120));
  ASSERT_EQ(taken["status"], "succeeded") << taken.dump();
  ASSERT_EQ(::kill(a.pid(), SIGCONT), 0);
  // a wakes, finds its claim gone, stops the run, and its late result is refused.
  EXPECT_TRUE(wait_until([&] {
    return metric(a.port(), "smcsim_results_refused_total{kind=\"job\"}") == 1;
  }, std::chrono::seconds(60))) << a.log();
  const json after = get_job(b.port(), id);
  EXPECT_EQ(after["status"], "succeeded");
  EXPECT_EQ(after["finished_at"], taken["finished_at"]);
  EXPECT_EQ(after["metrics"], taken["metrics"]);
  EXPECT_NE(a.log().find("lost the leases"), std::string::npos) << a.log();
}

TEST(PostgresCluster, AJobRunningOnOneNodeIsCanceledFromAnother) {
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  const std::string id = submit(a.port(), kLongJob);
  ASSERT_EQ(wait_for(a.port(), id, {"running"})["status"], "running");
  ServerProcess b(node_args(cluster.url()));
  const auto asked = std::chrono::steady_clock::now();
  const HttpResponse r = http(b.port(), "DELETE", "/v1/jobs/" + id);
  EXPECT_EQ(r.status, 202) << r.body;
  const json job = wait_for(b.port(), id, {"canceled"}, std::chrono::seconds(30));
  const auto took = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::steady_clock::now() - asked);
  EXPECT_EQ(job["status"], "canceled") << job.dump();
  std::cout << "[ cluster  ] canceled on the other node in " << took.count() << " ms\n";
  // The design: a 200 ms watcher tick and the run's own check; generous for a loaded CI.
  EXPECT_LT(took, std::chrono::seconds(5));
}

TEST(PostgresCluster, AJobRunningOnOneNodeShowsItsProgressOnAnother) {
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  // A percent of it (the runner's progress step) every 0.4 s in the -O1 sanitizer build (the
  // whole run about 40 s; 4 s with the default 4 substeps, too close to b's start), and
  // canceled at the end.
  const std::string id = submit(a.port(), R"({"name": "slow", "simulation": {"duration": 1000,
      "substeps": 40, "record_every": 100}})");
  ASSERT_EQ(wait_for(a.port(), id, {"running"})["status"], "running");
  // b starts after a has claimed the job, so a runs it; b reads it from the database.
  ServerProcess b(node_args(cluster.url()));
  // -1 once the job is no longer running (nothing left to see).
  const auto progress_on = [&](int port) {
    const json job = get_job(port, id);
    return job["status"] == "running" ? job["progress"].get<double>() : -1.0;
  };
  double first = 0;
  ASSERT_TRUE(wait_until([&] { return (first = progress_on(b.port())) != 0; }))
      << "b showed no progress of a job running on a";
  ASSERT_GT(first, 0) << "the job ended before b saw it run";
  // a publishes what its run has done: b is behind a, never ahead, and follows it.
  EXPECT_LE(first, progress_on(a.port()));
  EXPECT_LT(first, 1.0);
  double later = first;
  EXPECT_TRUE(wait_until([&] { return (later = progress_on(b.port())) != first; }));
  EXPECT_GT(later, first) << "b's progress went from " << first << " to " << later;
  EXPECT_LE(later, progress_on(a.port()));
  EXPECT_EQ(http(b.port(), "DELETE", "/v1/jobs/" + id).status, 202);
}

TEST(PostgresCluster, AWaitOnOneNodeAnswersWhenAnotherNodeStoresTheJob) {
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  ServerProcess b(node_args(cluster.url()));
  // Five times: a job runs on a, a request waits for it on b, a cancels it and stores it. b
  // hears of it from the database's NOTIFY; before, it read the job again once a second, which
  // answered after 500 ms on average.
  std::vector<std::int64_t> took;
  for (int round = 0; round < 5; ++round) {
    const std::string id = submit(a.port(), kLongJob);
    ASSERT_EQ(wait_for(a.port(), id, {"running"})["status"], "running");
    HttpResponse answer;
    std::chrono::steady_clock::time_point answered;
    std::thread waiter([&] {
      answer = http(b.port(), "GET", "/v1/jobs/" + id + "?wait=60");
      answered = std::chrono::steady_clock::now();
    });
    // The waiter is registered on b once b counts it (smcsim_waiting_requests).
    wait_until([&] {
      return http(b.port(), "GET", "/metrics").body.find("smcsim_waiting_requests 1") !=
             std::string::npos;
    });
    ASSERT_EQ(http(a.port(), "DELETE", "/v1/jobs/" + id).status, 202);
    const auto asked = std::chrono::steady_clock::now();
    waiter.join();
    EXPECT_EQ(body_json(answer)["status"], "canceled") << answer.body;
    took.push_back(
        std::chrono::duration_cast<std::chrono::milliseconds>(answered - asked).count());
  }
  std::sort(took.begin(), took.end());
  std::cout << "[ cluster  ] a wait on the other node answered " << took[0] << " to "
            << took.back() << " ms after the cancel on the node that ran the job\n";
  // The median: one stall of a loaded CI machine does not decide it. The once-a-second
  // re-read put it near 500 ms plus a's stop and store.
  EXPECT_LT(took[2], 400);
}

TEST(PostgresCluster, TwoNodesRacingOnOneIdempotencyKeyCreateOneJob) {
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  ServerProcess b(node_args(cluster.url()));
  for (int round = 0; round < 20; ++round) {
    const std::map<std::string, std::string> key{
        {"Idempotency-Key", "race-" + std::to_string(round)}};
    HttpResponse ra;
    HttpResponse rb;
    std::thread ta([&] { ra = post_job(a.port(), kQuickJob, key); });
    std::thread tb([&] { rb = post_job(b.port(), kQuickJob, key); });
    ta.join();
    tb.join();
    ASSERT_TRUE(ra.status == 202 || ra.status == 200) << ra.status << " " << ra.body;
    ASSERT_TRUE(rb.status == 202 || rb.status == 200) << rb.status << " " << rb.body;
    EXPECT_EQ(body_json(ra)["id"], body_json(rb)["id"]) << "round " << round;
  }
  const json page = body_json(http(a.port(), "GET", "/v1/jobs?limit=100"));
  EXPECT_EQ(page["jobs"].size(), 20U);
}

TEST(PostgresCluster, SweepsPostedOnTwoNodesAtOnceNeverPassTheActiveSweepBound) {
  OwnCluster cluster;
  std::vector<std::string> args = node_args(cluster.url());
  args.insert(args.end(), {"--max-active-sweeps", "3"});
  ServerProcess a(args);
  ServerProcess b(args);
  // Sweeps of two long points: each stays active until canceled.
  const std::string body = R"({"mode": "grid", "base": {"simulation": {"duration": 2000,
      "substeps": 100, "record_every": 1000}}, "vary": {"/controller/tau0": [40, 60]}})";
  for (int round = 0; round < 3; ++round) {
    std::vector<HttpResponse> got(12);
    std::vector<std::thread> posters;
    for (std::size_t i = 0; i < got.size(); ++i) {
      posters.emplace_back([&, i] {
        got[i] = http((i % 2 == 0 ? a : b).port(), "POST", "/v1/sweeps", body);
      });
    }
    for (std::thread& t : posters) t.join();
    std::vector<std::string> accepted;
    for (const HttpResponse& r : got) {
      if (r.status == 202) {
        accepted.push_back(body_json(r)["id"]);
      } else {
        EXPECT_EQ(r.status, 503) << r.body;
      }
    }
    EXPECT_EQ(accepted.size(), 3U) << "round " << round;
    for (const std::string& id : accepted) {
      const int canceled = http(a.port(), "DELETE", "/v1/sweeps/" + id).status;
      EXPECT_TRUE(canceled == 200 || canceled == 202) << canceled;
      EXPECT_EQ(wait_for_sweep(b.port(), id)["status"], "canceled");
    }
  }
}

TEST(PostgresCluster, ASweepPostBehindAStalledAdmissionIsRefusedAfterSecondsNotHeld) {
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  // A session that holds the sweep admission's lock, as a node stalled inside it would (the
  // key is server/store/pg_sweep_store.cpp's kSweepAdmissionLock), until it is terminated
  // below; its minute is only a backstop.
  std::thread holder([&] {
    const std::string sql = "/usr/bin/psql -X -q -h " + cluster.dir() +
                            " -p 5432 -U postgres -d faults -c 'SELECT pg_advisory_lock(" +
                            std::to_string(0x736d6373696d0005LL) +
                            ")' -c 'SELECT pg_sleep(60)' > /dev/null 2>&1";
    (void)std::system(sql.c_str());  // fails once terminated, as it should
  });
  ASSERT_TRUE(wait_until([&] {
    return psql_value(cluster.dir(),
                      "SELECT COUNT(*) FROM pg_locks WHERE locktype = 'advisory' AND granted") ==
           "1";
  }));
  const std::string body =
      R"({"mode": "grid", "base": {"simulation": {"duration": 0.1}}, "vary": {"/controller/tau0": [40]}})";
  const auto start = std::chrono::steady_clock::now();
  const HttpResponse refused = http(a.port(), "POST", "/v1/sweeps", body);
  const auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_EQ(refused.status, 503) << refused.body;
  EXPECT_EQ(refused.header("retry-after"), "1");
  EXPECT_NE(body_json(refused)["detail"].get<std::string>().find("admitting a sweep"),
            std::string::npos);
  // It tried for its 5 s, then answered (the holder still holds it).
  EXPECT_GE(waited, std::chrono::seconds(5));
  EXPECT_EQ(http(a.port(), "GET", "/healthz").status, 200);
  // The holder's session ends, and the lock with it.
  EXPECT_EQ(psql_value(cluster.dir(), "SELECT COUNT(pg_terminate_backend(pid)) FROM pg_locks "
                                      "WHERE locktype = 'advisory' AND granted"),
            "1");
  holder.join();
  const HttpResponse accepted = http(a.port(), "POST", "/v1/sweeps", body);
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  EXPECT_EQ(wait_for_sweep(a.port(), body_json(accepted)["id"])["status"], "succeeded");
}

TEST(PostgresCluster, AStudyOnTwoNodesIsTheStudyOnOne) {
  // Its generations' designs spread over both nodes; each next generation is planned once,
  // under the sweep's row lock, by whichever node finished the last design.
  const std::string body = R"({"mode": "optimize", "base": {"trajectory": {"period": 2}, "simulation": {"duration": 0.5}},
    "vary": {"/controller/tau0": {"from": 20, "to": 2000, "scale": "log"},
             "/controller/c/0": {"from": 1, "to": 40}},
    "objectives": [{"metric": "torque_variation"}],
    "constraints": [{"metric": "rms_ee_error", "max": 0.01}],
    "algorithm": {"name": "cmaes", "population": 8, "seed": 4}, "budget": 32})";
  json one;
  {
    OwnCluster cluster;
    ServerProcess alone(node_args(cluster.url()));
    const std::string id = submit_sweep(alone.port(), body);
    one = wait_for_sweep(alone.port(), id, std::chrono::seconds(300));
  }
  OwnCluster cluster;
  ServerProcess a(node_args(cluster.url()));
  ServerProcess b(node_args(cluster.url()));
  const std::string id = submit_sweep(a.port(), body);
  const json two = wait_for_sweep(b.port(), id, std::chrono::seconds(300));
  ASSERT_EQ(one["status"], "succeeded") << one.dump();
  ASSERT_EQ(two["status"], "succeeded") << two.dump();
  EXPECT_EQ(one["result"], two["result"]);
  EXPECT_EQ(b.log().find("planner failed"), std::string::npos) << b.log();
  EXPECT_EQ(a.log().find("planner failed"), std::string::npos) << a.log();
}

}  // namespace
}  // namespace smcsim::testing
