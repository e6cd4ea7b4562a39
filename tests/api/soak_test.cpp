// 10,000 jobs through one server process: its resident memory levels off (no growth per job
// beyond a stated bound) and, under `make test`'s AddressSanitizer with detect_leaks=1, the
// process exits without a leak report.
#include <gtest/gtest.h>

#include <csignal>
#include <cstdlib>
#include <fstream>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

// 20 control periods: the cost is the HTTP, the store and the bookkeeping, which is where a
// leak per job would be.
const std::string kTinyJob =
    R"({"trajectory": {"period": 0.02}, "simulation": {"duration": 0.02}})";

TEST(Soak, TenThousandJobsLevelOffInMemoryAndLeakNothing) {
  TempDir dir;
  // ASan keeps freed memory in a quarantine (256 MiB by default), which would show as growth:
  // a small one lets RSS mean the live heap. Leak detection stays on.
  const char* inherited = std::getenv("ASAN_OPTIONS");
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--queue-limit", "100000"},
                       {{"ASAN_OPTIONS", std::string(inherited ? inherited : "") +
                                             ":quarantine_size_mb=1:detect_leaks=1"}});
  const int port = server.port();
  constexpr int kJobs = 10000;
  constexpr int kWarmUp = 1000;
  std::string last;
  long rss_warm = 0;
  for (int i = 0; i < kJobs; ++i) {
    last = submit(port, kTinyJob);
    ASSERT_EQ(last.size(), 32u) << "post " << i;
    if (i + 1 == kWarmUp) {
      ASSERT_EQ(wait_for(port, last)["status"], "succeeded");
      rss_warm = rss_kib(server.pid());
    }
  }
  ASSERT_EQ(wait_for(port, last)["status"], "succeeded");
  // The last job posted is not the last to finish: two workers claim jobs in pairs, and the
  // other worker's pair may still be running.
  HttpResponse metrics;
  wait_until(
      [&] {
        metrics = http(port, "GET", "/metrics");
        return metrics.body.find("smcsim_jobs{status=\"succeeded\"} 10000") != std::string::npos;
      },
      std::chrono::seconds(60));
  EXPECT_NE(metrics.body.find("smcsim_jobs{status=\"succeeded\"} 10000"), std::string::npos)
      << metrics.body.substr(0, 600);
  const long rss_end = rss_kib(server.pid());
  // Measured: 3.2 MiB over the 9,000 jobs after the warm-up (SQLite's page cache filling,
  // allocator slack). 16 MiB, under 2 kB a job, is the bound: a per-job leak of the job's
  // spec and record alone would be about that.
  EXPECT_LT(rss_end - rss_warm, 16 * 1024)
      << "warm " << rss_warm << " KiB, end " << rss_end << " KiB";
  std::printf("Soak: RSS after %d jobs %ld KiB, after %d jobs %ld KiB (growth %ld KiB)\n", kWarmUp,
              rss_warm, kJobs, rss_end, rss_end - rss_warm);
  // A clean exit: LeakSanitizer (make test sets detect_leaks=1) makes it nonzero on a leak.
  EXPECT_EQ(server.stop(SIGTERM), 0) << server.log().substr(0, 4000);
}

}  // namespace
}  // namespace smcsim::testing
