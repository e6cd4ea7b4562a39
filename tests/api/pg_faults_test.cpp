// Faults of the PostgreSQL store (issue 16) that stop the database itself: each test has a
// cluster of its own (tests/pg/pg_cluster.sh), not the Pg.* runs' shared one.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <mutex>
#include <random>
#include <set>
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
  ServerProcess server({"--db", cluster.url(), "--workers", "2"});
  ASSERT_EQ(readyz(server.port()), 200);

  // One client posting jobs throughout: each answer is a 202 (recorded) or, while the database
  // is down, a 503 with Retry-After; nothing else.
  std::mutex mutex;
  std::vector<std::string> accepted;
  std::atomic<int> refused{0};
  std::atomic<bool> done{false};
  std::vector<std::string> unexpected;
  std::thread poster([&] {
    for (int i = 0; i < 400 && !done; ++i) {
      const HttpResponse r = post_job(server.port(), kQuickJob);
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
  EXPECT_TRUE(wait_until([&] { return readyz(server.port()) == 503; }, std::chrono::seconds(30)))
      << "/readyz did not report the database gone";
  EXPECT_TRUE(wait_until([&] { return refused >= 2; }, std::chrono::seconds(60)))
      << "no POST was refused while the database was down";
  const std::size_t before_resume = accepted_count();
  cluster.resume();
  EXPECT_TRUE(wait_until([&] { return readyz(server.port()) == 200; }, std::chrono::seconds(60)))
      << "/readyz did not recover";
  EXPECT_TRUE(wait_until([&] { return accepted_count() >= before_resume + 40; }))
      << "POSTs were not accepted again after the database came back";
  done = true;
  poster.join();
  EXPECT_THAT(unexpected, ::testing::IsEmpty());

  // Every accepted job ran, once: none lost, none left running.
  const std::set<std::string> ids(accepted.begin(), accepted.end());
  EXPECT_EQ(ids.size(), accepted.size());
  for (const std::string& id : ids) {
    const json job = wait_for(server.port(), id);
    EXPECT_EQ(job["status"], "succeeded") << id << " " << job.dump();
  }
  for (const char* left : {"queued", "running"}) {
    const json page = body_json(http(server.port(), "GET", std::string("/v1/jobs?status=") + left));
    EXPECT_TRUE(page["jobs"].empty()) << left << ": " << page.dump();
  }
  EXPECT_NE(server.log().find("store"), std::string::npos)
      << "the outage left no trace in the log";
}

}  // namespace
}  // namespace smcsim::testing
