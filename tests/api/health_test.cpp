#include <gtest/gtest.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>

#include "harness.hpp"

namespace smcsim::testing {
namespace {

TEST(Health, ServesHealthzLivezAndReadyzOnAFreeLoopbackPort) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  for (const char* path : {"/healthz", "/livez", "/readyz"}) {
    const HttpResponse r = http(server.port(), "GET", path);
    EXPECT_EQ(r.status, 200) << path << ": " << r.body;
    EXPECT_NE(r.body.find("\"ok\""), std::string::npos) << r.body;
  }
}

TEST(Health, HealthcheckModeExitsZeroOnlyForAHealthyServer) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  const std::string url = "http://127.0.0.1:" + std::to_string(server.port()) + "/healthz";
  EXPECT_EQ(std::system((std::string(SMCSIM_BINARY) + " --healthcheck " + url).c_str()), 0);
  const std::string missing = "http://127.0.0.1:" + std::to_string(server.port()) + "/nope";
  EXPECT_NE(std::system((std::string(SMCSIM_BINARY) + " --healthcheck " + missing).c_str()), 0);
}

TEST(Health, SigtermStopsTheServerCleanly) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  EXPECT_EQ(http(server.port(), "GET", "/healthz").status, 200);
  EXPECT_EQ(server.stop(SIGTERM), 0) << server.log();
}

TEST(Health, CreatesTheDatabaseDirectory) {
  TempDir dir;
  const std::string db = dir.path() + "/nested/data/smcsim.db";
  ServerProcess server({"--db", db});
  EXPECT_EQ(http(server.port(), "GET", "/healthz").status, 200);
  EXPECT_TRUE(std::filesystem::exists(db));
}

}  // namespace
}  // namespace smcsim::testing

namespace smcsim::testing {
namespace {

TEST(Health, ASecondServerOnAPortInUseFailsInsteadOfSharingIt) {
  TempDir dir;
  ServerProcess first({"--db", dir.path() + "/a.db"});
  // timeout: were the port shared, the second server would keep running.
  const std::string command = "timeout 10 " + std::string(SMCSIM_BINARY) +
                              " --host 127.0.0.1 --port " + std::to_string(first.port()) +
                              " --db '" + test_db(dir.path() + "/b.db") + "' > /dev/null 2>&1";
  EXPECT_NE(std::system(command.c_str()), 0);
  EXPECT_EQ(http(first.port(), "GET", "/healthz").status, 200);
}

}  // namespace
}  // namespace smcsim::testing
