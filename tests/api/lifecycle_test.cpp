// Durability and lifecycle: kill -9, SIGTERM drain, many concurrent clients.
#include <gtest/gtest.h>

#include <atomic>
#include <csignal>
#include <iostream>
#include <random>
#include <thread>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

/// 2e6 RK4 steps (2e4 control periods of 100 substeps): measured at 1.5 s in the -O1 ASan
/// build and 0.56 s under ThreadSanitizer, so a poll every 20 ms sees it running. With the
/// default 4 substeps it took 0.09-0.25 s, too close to that.
const char* const kMediumJob = R"({"name": "medium", "trajectory": {"period": 20},
    "simulation": {"duration": 20, "substeps": 100}})";

TEST(Lifecycle, KillDashNineLosesNoAcceptedJob) {
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  std::vector<std::string> ids;
  {
    ServerProcess server({"--db", db, "--workers", "1"});
    ids.push_back(submit(server.port(), kMediumJob));
    ASSERT_EQ(wait_for(server.port(), ids[0], {"running"})["status"], "running");
    for (int i = 0; i < 4; ++i) ids.push_back(submit(server.port(), kQuickJob));
    EXPECT_EQ(server.stop(SIGKILL), 128 + SIGKILL);  // one running, four queued
  }
  EXPECT_EQ(integrity_check(db), "ok");
  ServerProcess restarted({"--db", db, "--workers", "2"});
  for (const std::string& id : ids) {
    EXPECT_EQ(wait_for(restarted.port(), id)["status"], "succeeded") << id;
  }
  const json list = body_json(http(restarted.port(), "GET", "/v1/jobs?limit=500"));
  EXPECT_EQ(list["jobs"].size(), ids.size());  // nothing duplicated
}

TEST(Lifecycle, SigtermDrainsRefusesNewWorkAndRequeuesWhatCannotFinish) {
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  std::string long_id, queued_id;
  {
    ServerProcess server({"--db", db, "--workers", "1"});
    long_id = submit(server.port(), kLongJob);
    ASSERT_EQ(wait_for(server.port(), long_id, {"running"})["status"], "running");
    // Simulating, not only claimed: a SIGTERM between the claim and the worker's taking it on
    // re-queues it at once, with no drain to see.
    ASSERT_TRUE(wait_until([&] { return get_job(server.port(), long_id)["progress"] > 0.0; }));
    queued_id = submit(server.port(), kQuickJob);
    ::kill(server.pid(), SIGTERM);
    // During the grace period the server still answers, but is not ready and takes no jobs.
    EXPECT_TRUE(wait_until([&] {
      try {
        return http(server.port(), "GET", "/readyz").status == 503;
      } catch (const std::exception&) {
        return false;
      }
    }));
    try {
      const HttpResponse refused = post_job(server.port(), kQuickJob);
      EXPECT_EQ(refused.status, 503);
      EXPECT_FALSE(refused.header("retry-after").empty());
    } catch (const std::exception&) {
      // Already stopped listening: also a refusal.
    }
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(server.stop(SIGTERM), 0) << server.log();
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10))
        << "must exit within Docker's stop timeout";
  }
  EXPECT_EQ(integrity_check(db), "ok");
  ServerProcess restarted({"--db", db, "--workers", "1"});
  // The long job went back to the queue and runs again; the queued one waits behind it.
  EXPECT_EQ(wait_for(restarted.port(), long_id, {"running"})["status"], "running");
  EXPECT_EQ(get_job(restarted.port(), queued_id)["status"], "queued");
  EXPECT_EQ(http(restarted.port(), "DELETE", "/v1/jobs/" + long_id).status, 202);
  EXPECT_EQ(wait_for(restarted.port(), queued_id)["status"], "succeeded");
}

TEST(Lifecycle, SigtermLetsAShortRunningJobFinish) {
  // Under the 5 s grace in the sanitizer builds (kMediumJob). Whether it finishes in time is not
  // assumed (a loaded machine may be slower): the drain's length says which case happened, and
  // each has its own invariant.
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  std::string id;
  std::chrono::steady_clock::duration drain{};
  {
    ServerProcess server({"--db", db});
    id = submit(server.port(), kMediumJob);
    ASSERT_EQ(wait_for(server.port(), id, {"running", "succeeded"})["status"], "running");
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(server.stop(SIGTERM), 0);
    drain = std::chrono::steady_clock::now() - start;
  }
  ServerProcess restarted({"--db", db});
  if (drain < std::chrono::milliseconds(4900)) {
    EXPECT_EQ(get_job(restarted.port(), id)["status"], "succeeded") << "finished during the drain";
  } else {
    EXPECT_EQ(wait_for(restarted.port(), id)["status"], "succeeded") << "re-queued, then run";
  }
}

TEST(Lifecycle, FiftyConcurrentClientsAreAllAcceptedOrRefusedNoneLostOrDuplicated) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--queue-limit", "20"});
  constexpr int kClients = 50;
  std::vector<int> status(kClients, 0);
  std::vector<std::string> ids(kClients);
  std::vector<std::thread> clients;
  for (int i = 0; i < kClients; ++i) {
    clients.emplace_back([&, i] {
      try {
        const HttpResponse r = post_job(server.port(), kQuickJob);
        status[static_cast<std::size_t>(i)] = r.status;
        if (r.status == 202) ids[static_cast<std::size_t>(i)] = body_json(r)["id"];
      } catch (const std::exception&) {
        status[static_cast<std::size_t>(i)] = -1;
      }
    });
  }
  for (std::thread& t : clients) t.join();
  std::set<std::string> accepted;
  for (int i = 0; i < kClients; ++i) {
    const int s = status[static_cast<std::size_t>(i)];
    EXPECT_TRUE(s == 202 || s == 503) << "client " << i << " got " << s;
    if (s == 202) accepted.insert(ids[static_cast<std::size_t>(i)]);
  }
  EXPECT_EQ(accepted.size(),
            static_cast<std::size_t>(std::count(status.begin(), status.end(), 202)));
  for (const std::string& id : accepted) {
    EXPECT_EQ(wait_for(server.port(), id)["status"], "succeeded");
  }
  const json list = body_json(http(server.port(), "GET", "/v1/jobs?limit=500"));
  std::set<std::string> stored;
  for (const json& j : list["jobs"]) stored.insert(j["id"]);
  EXPECT_EQ(stored, accepted);
  EXPECT_EQ(list["jobs"].size(), accepted.size());
}

}  // namespace
}  // namespace smcsim::testing

namespace smcsim::testing {
namespace {

TEST(CrashLoop, TwentyKillsDuringTwoHundredPostsLoseAndDuplicateNothing) {
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  std::mt19937 rng(2026);  // fixed seed: the same kill moments every run
  std::uniform_int_distribution<int> delay_ms(0, 400);
  std::set<std::string> accepted;
  int posted = 0;
  for (int round = 0; round < 20; ++round) {
    ServerProcess server({"--db", db, "--workers", "2"});
    std::atomic<bool> stop{false};
    std::vector<std::string> round_accepted;
    std::thread poster([&] {
      for (int i = 0; i < 10 && !stop; ++i) {
        const std::string name = "crash-" + std::to_string(round) + "-" + std::to_string(i);
        try {
          const HttpResponse r =
              post_job(server.port(),
                       R"({"name": ")" + name +
                           R"(", "trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})");
          if (r.status == 202) round_accepted.push_back(body_json(r)["id"]);
        } catch (const std::exception&) {
          return;  // the server died under this request: its fate is unknown, not lost
        }
      }
    });
    // Fault injection at a seeded random moment (not a wait for anything).
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    server.stop(SIGKILL);
    stop = true;
    poster.join();
    posted += 10;
    accepted.insert(round_accepted.begin(), round_accepted.end());
    ASSERT_EQ(integrity_check(db), "ok") << "after kill " << round;
  }
  ASSERT_GT(accepted.size(), 20u) << "the kills came too early to test anything";
  ServerProcess final_server({"--db", db, "--workers", "2"});
  for (const std::string& id : accepted) {
    EXPECT_EQ(wait_for(final_server.port(), id)["status"], "succeeded") << id;
  }
  const json list = body_json(http(final_server.port(), "GET", "/v1/jobs?limit=500"));
  std::set<std::string> names;
  for (const json& j : list["jobs"]) {
    EXPECT_TRUE(names.insert(j["name"].get<std::string>()).second) << "duplicate " << j["name"];
    EXPECT_EQ(wait_for(final_server.port(), j["id"])["status"], "succeeded");
  }
  EXPECT_GE(names.size(), accepted.size());
  EXPECT_LE(static_cast<int>(names.size()), posted);
  std::cout << "crash loop: " << posted << " posts, " << accepted.size() << " acknowledged, "
            << names.size() << " stored, 20 kill -9\n";
}

}  // namespace
}  // namespace smcsim::testing
