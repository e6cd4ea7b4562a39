// A full database (here the --max-db-mb cap, which fails writes with SQLITE_FULL exactly as a
// full disk does): the job whose trace cannot be stored ends failed with a 507 problem, reads
// go on, and jobs succeed again once space is freed.
#include <gtest/gtest.h>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

TEST(DiskFull, TraceThatDoesNotFitFailsThe507WayReadsGoOnAndSpaceComesBack) {
  TempDir dir;
  // 1 MiB: about 14 paper jobs with their traces (63 kB stored each), past the schema's pages.
  const std::string body = "{}";
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--max-db-mb", "1", "--workers", "1"});
  const int port = server.port();
  std::vector<std::string> succeeded;
  json failed;
  for (int i = 0; i < 40 && failed.is_null(); ++i) {
    const HttpResponse r = post_job(port, body);
    if (r.status == 507) break;  // even the job row did not fit: also a clean answer
    ASSERT_EQ(r.status, 202) << r.body;
    const json job = wait_for(port, body_json(r)["id"]);
    if (job["status"] == "succeeded") {
      succeeded.push_back(job["id"]);
    } else {
      failed = job;
    }
  }
  ASSERT_FALSE(failed.is_null()) << "40 paper jobs fitted into 1 MiB";
  EXPECT_EQ(failed["status"], "failed");
  EXPECT_EQ(failed["error"]["status"], 507) << failed.dump();
  EXPECT_NE(failed["error"]["detail"].get<std::string>().find("could not be written"),
            std::string::npos);
  ASSERT_GE(succeeded.size(), 2u);
  // Reads are served: jobs, a stored trace, a plot, the list, readiness.
  EXPECT_EQ(http(port, "GET", "/v1/jobs/" + succeeded[0]).status, 200);
  EXPECT_EQ(http(port, "GET", "/v1/jobs/" + succeeded[0] + "/trace?channels=t,q1").status, 200);
  EXPECT_EQ(http(port, "GET", "/v1/jobs/" + succeeded[0] + "/plots/torques.svg").status, 200);
  EXPECT_EQ(http(port, "GET", "/v1/jobs").status, 200);
  EXPECT_EQ(http(port, "GET", "/readyz").status, 200);
  // Free the space: the freed pages are reused and the next job succeeds.
  for (const std::string& id : succeeded) {
    EXPECT_EQ(http(port, "DELETE", "/v1/jobs/" + id).status, 204);
  }
  const std::string again = submit(port, "{}");
  EXPECT_EQ(wait_for(port, again)["status"], "succeeded");
  EXPECT_EQ(http(port, "GET", "/v1/jobs/" + again + "/trace?channels=t").status, 200);
  EXPECT_NE(server.log().find("could not store the result"), std::string::npos);
}

}  // namespace
}  // namespace smcsim::testing
