// Plot endpoints over HTTP: content, caching, errors, comparison.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

class PlotsApi : public ::testing::Test {
 protected:
  TempDir dir_;
  ServerProcess server_{{"--db", dir_.path() + "/smcsim.db"}};
  int port() const { return server_.port(); }
};

TEST_F(PlotsApi, EveryKindIsServedAsSvgWithAStrongETagAnd304) {
  const std::string id = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), id)["status"], "succeeded");
  for (const char* kind :
       {"workspace", "joints", "errors", "torques", "sliding", "phase", "spectrum", "dashboard"}) {
    const std::string target = "/v1/jobs/" + id + "/plots/" + kind + ".svg";
    const HttpResponse r = http(port(), "GET", target);
    ASSERT_EQ(r.status, 200) << kind << ": " << r.body.substr(0, 200);
    EXPECT_EQ(r.header("content-type"), "image/svg+xml");
    EXPECT_TRUE(r.body.starts_with("<?xml")) << kind;
    const std::string etag = r.header("etag");
    ASSERT_FALSE(etag.empty());
    EXPECT_EQ(etag.front(), '"');  // strong: not W/
    EXPECT_EQ(r.header("cache-control"), "public, max-age=31536000, immutable");
    const HttpResponse again = http(port(), "GET", target, "", {{"If-None-Match", etag}});
    EXPECT_EQ(again.status, 304) << kind;
    EXPECT_TRUE(again.body.empty());
    EXPECT_EQ(again.header("etag"), etag);
  }
  // Another size is another representation.
  const std::string base = "/v1/jobs/" + id + "/plots/torques.svg";
  EXPECT_NE(http(port(), "GET", base + "?width=640&height=300").header("etag"),
            http(port(), "GET", base).header("etag"));
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/errors.svg?scale=log").status, 200);
}

TEST_F(PlotsApi, TracesAreCachedToo) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse r = http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t", "",
                 {{"If-None-Match", "\"other\", " + r.header("etag")}})
                .status,
            304);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t", "",
                 {{"If-None-Match", "\"other\""}})
                .status,
            200);
}

TEST_F(PlotsApi, LargeResponsesAreGzippedWhenAsked) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse r = http(port(), "GET", "/v1/jobs/" + id + "/plots/dashboard.svg", "",
                              {{"Accept-Encoding", "gzip"}});
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.header("content-encoding"), "gzip");
  EXPECT_EQ(static_cast<unsigned char>(r.body[0]), 0x1f);  // gzip magic
}

TEST_F(PlotsApi, UnknownKindBadSizeAndUnfinishedJobAreProblems) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse unknown = http(port(), "GET", "/v1/jobs/" + id + "/plots/bode.svg");
  EXPECT_EQ(unknown.status, 404);
  EXPECT_NE(unknown.body.find("workspace"), std::string::npos) << "lists the kinds";
  EXPECT_NE(unknown.body.find("spectrum"), std::string::npos) << "lists the kinds";
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.png").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.svg?width=5").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.svg?width=1e9").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/errors.svg?scale=db").status, 400);

  const std::string long_id = submit(port(), kLongJob);
  wait_for(port(), long_id, {"running"});
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + long_id + "/plots/workspace.svg").status, 409);
  http(port(), "DELETE", "/v1/jobs/" + long_id);
}

TEST_F(PlotsApi, ADivergedJobShowsItsSamplesUpToTheDivergenceMarkedIncomplete) {
  const std::string id = submit(port(), kDivergingJob);
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "failed") << job.dump();
  const std::int64_t samples = job["samples"].get<std::int64_t>();
  ASSERT_GT(samples, 1);
  ASSERT_LT(samples, 501);  // 5 s at 10 ms in full
  EXPECT_EQ(job["complete"], false);
  const json trace = body_json(http(port(), "GET", "/v1/jobs/" + id + "/trace"));
  const json& t = trace["channels"]["t"];
  const double stopped = t.back().get<double>();
  // How far it got, not 0: the last sample's time over the duration (t_k = k Ts, so within
  // rounding of the decimal).
  EXPECT_NEAR(job["progress"].get<double>(), stopped / 5.0, 1e-12);
  EXPECT_GT(job["progress"].get<double>(), 0.0);
  // Its metrics, over the samples it has: every one a number, and the largest torque and the
  // last tip error are those of the trace.
  ASSERT_TRUE(job["metrics"].is_object()) << job.dump();
  double max_tau = 0.0;
  for (const char* c : {"tau1", "tau2"}) {
    for (const json& v : trace["channels"][c])
      max_tau = std::max(max_tau, std::abs(v.get<double>()));
  }
  EXPECT_EQ(job["metrics"]["max_abs_tau"].get<double>(), max_tau);
  const auto last = [&](const char* c) { return trace["channels"][c].back().get<double>(); };
  EXPECT_DOUBLE_EQ(job["metrics"]["final_ee_error"].get<double>(),
                   std::hypot(last("xd") - last("x"), last("yd") - last("y")));
  EXPECT_TRUE(job["bounds"].is_object());
  // Every plot, the report and a comparison answer from those samples, marked incomplete.
  for (const auto& [kind, href] : job["links"]["plots"].items()) {
    const HttpResponse r = http(port(), "GET", href.get<std::string>());
    ASSERT_EQ(r.status, 200) << kind << ": " << r.body.substr(0, 300);
    EXPECT_EQ(r.header("x-trace-complete"), "false") << kind;
    EXPECT_NE(r.body.find("(incomplete: failed at t = "), std::string::npos) << kind;
  }
  const HttpResponse report = http(port(), "GET", "/v1/jobs/" + id + "/report");
  ASSERT_EQ(report.status, 200) << report.body.substr(0, 300);
  EXPECT_EQ(report.header("x-trace-complete"), "false");
  const std::string quick = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), quick)["status"], "succeeded");
  EXPECT_EQ(
      http(port(), "GET", "/v1/jobs/" + quick + "/plots/joints.svg").header("x-trace-complete"),
      "true");
  const HttpResponse both =
      http(port(), "GET", "/v1/plots/compare.svg?kind=errors&jobs=" + quick + "," + id);
  ASSERT_EQ(both.status, 200) << both.body.substr(0, 300);
  EXPECT_EQ(both.header("x-trace-complete"), "false");
}

TEST_F(PlotsApi, CompareOverlaysUpToEightJobs) {
  std::vector<std::string> ids;
  for (int i = 0; i < 8; ++i) {
    ids.push_back(submit(
        port(), R"({"name": "phi )" + std::to_string(i) +
                    R"(", "controller": {"boundary_layer": )" + std::to_string(0.05 * i) +
                    R"(}, "trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})"));
  }
  std::string all;
  for (const std::string& id : ids) {
    wait_for(port(), id);
    all += (all.empty() ? "" : ",") + id;
  }
  for (const char* kind : {"workspace", "torques", "errors", "sliding"}) {
    const HttpResponse r =
        http(port(), "GET", "/v1/plots/compare.svg?kind=" + std::string(kind) + "&jobs=" + all);
    ASSERT_EQ(r.status, 200) << kind << r.body.substr(0, 200);
    for (int i = 0; i < 8; ++i) {
      EXPECT_NE(r.body.find("phi " + std::to_string(i)), std::string::npos) << kind << " legend";
    }
  }
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=" + ids[0]).status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=" + all + "," + ids[0]).status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=nope").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=" + ids[0] + "&kind=phase").status,
            400);
}

}  // namespace
}  // namespace smcsim::testing

namespace smcsim::testing {
namespace {

TEST(PlotsApiLabels, UnnamedJobsAreLabelledByControllerAndGains) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  const std::string a =
      submit(server.port(), R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5},
      "controller": {"tau0": 40, "boundary_layer": 0.05}})");
  const std::string b =
      submit(server.port(), R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5},
      "controller": {"type": "super_twisting"}})");
  wait_for(server.port(), a);
  wait_for(server.port(), b);
  const HttpResponse r =
      http(server.port(), "GET", "/v1/plots/compare.svg?kind=torques&jobs=" + a + "," + b);
  ASSERT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("unit_vector phi=0.05 tau0=40"), std::string::npos);
  EXPECT_NE(r.body.find("super_twisting k1=30,10 k2=200,50"), std::string::npos);
}

}  // namespace
}  // namespace smcsim::testing
