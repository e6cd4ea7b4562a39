// The routes in-process: App over a temporary database, requests dispatched without a socket.
#include "app.hpp"

#include <gtest/gtest.h>

#include "temp_dir.hpp"

#include <chrono>
#include <thread>

#include <nlohmann/json.hpp>

namespace smcsim::server {
namespace {

using nlohmann::json;

class AppTest : public ::testing::Test {
 protected:
  void SetUp() override {
    config_.db = dir_.file("sub/app.db");  // the App creates the missing directory
    config_.workers = 1;
  }

  static Request request(std::string method, std::string path, std::string body = "") {
    Request r;
    r.method = std::move(method);
    r.path = std::move(path);
    r.body = std::move(body);
    if (!r.body.empty()) r.headers["Content-Type"] = "application/json";
    return r;
  }

  testing::TempDir dir_;
  Config config_;
};

TEST_F(AppTest, PostThenGetWithoutASocket) {
  App app(config_);
  const Response posted = app.router().dispatch(request("POST", "/v1/jobs", R"({"name": "a"})"));
  ASSERT_EQ(posted.status, 202) << posted.body;
  const std::string id = json::parse(posted.body)["id"];
  EXPECT_EQ(posted.header("Location"), "/v1/jobs/" + id);

  json job;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  do {
    job = json::parse(app.router().dispatch(request("GET", "/v1/jobs/" + id)).body);
    if (job["status"] == "succeeded") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // polling interval
  } while (std::chrono::steady_clock::now() < deadline);
  EXPECT_EQ(job["status"], "succeeded");
  EXPECT_EQ(job["name"], "a");
}

TEST_F(AppTest, DrainingRefusesJobsAndIsNotReady) {
  App app(config_);
  EXPECT_EQ(app.router().dispatch(request("GET", "/readyz")).status, 200);
  app.begin_drain();
  EXPECT_EQ(app.router().dispatch(request("GET", "/readyz")).status, 503);
  EXPECT_EQ(app.router().dispatch(request("GET", "/livez")).status, 200);
  const Response refused = app.router().dispatch(request("POST", "/v1/jobs", "{}"));
  EXPECT_EQ(refused.status, 503);
  EXPECT_TRUE(refused.header("Retry-After"));
  app.finish_work();
  EXPECT_EQ(app.router().dispatch(request("GET", "/readyz")).status, 503);
}

TEST_F(AppTest, HeadIsServedLikeGet) {
  App app(config_);
  EXPECT_EQ(app.router().dispatch(request("HEAD", "/v1/jobs")).status, 200);
}

}  // namespace
}  // namespace smcsim::server
