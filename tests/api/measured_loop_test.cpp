// Jobs with an actuator and a sensor section end to end: the 23-channel trace in JSON and CSV,
// the chattering prediction, the *_cmd metrics, the bounds' assumption, the errors that name
// the field, and seeded noise that gives the same bits when a trace is simulated again (an
// evicted job's, a sweep point's).
#include <gtest/gtest.h>

#include <csignal>
#include <string>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

// The componentwise relay on a 5 ms drive with a 2-period delay, 16-bit encoders, velocity by
// differencing through a 100 Hz low-pass, and seeded noise on the angles; 1 s.
const char* const kRealArm = R"({"name": "real arm",
  "controller": {"type": "componentwise", "c": [10, 10], "tau0": [100, 30]},
  "actuator": {"time_constant": [0.005, 0.005], "delay_periods": 2},
  "sensor": {"resolution": [9.587379924285257e-05, 9.587379924285257e-05],
             "velocity": "difference", "velocity_cutoff": 100,
             "noise": {"q": [1e-5, 1e-5], "seed": 11}},
  "simulation": {"duration": 1}})";

class MeasuredLoop : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<ServerProcess>(
        std::vector<std::string>{"--db", dir_.path() + "/smcsim.db"});
  }
  int port() const { return server_->port(); }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(MeasuredLoop, AJobOnARealArmServesItsCommandMeasurementPredictionAndAssumption) {
  const std::string id = submit(port(), kRealArm);
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  // The resolved spec says what ran, both sections whole.
  EXPECT_EQ(job["spec"]["actuator"]["delay_periods"], 2);
  EXPECT_EQ(job["spec"]["sensor"]["velocity"], "difference");
  EXPECT_EQ(job["spec"]["sensor"]["noise"]["dq"], json::array({0.0, 0.0}));

  const json trace = body_json(http(port(), "GET", "/v1/jobs/" + id + "/trace"));
  ASSERT_EQ(trace["channels"].size(), 23u) << trace.dump().substr(0, 300);
  for (const char* c : {"tau_cmd1", "tau_cmd2", "q1_meas", "q2_meas", "dq1_meas", "dq2_meas"}) {
    EXPECT_EQ(trace["channels"][c].size(), 1001u) << c;
  }
  EXPECT_EQ(trace["units"]["tau_cmd1"], "N·m");
  EXPECT_EQ(trace["units"]["dq2_meas"], "rad/s");
  // The relay's command is ±tau0; the lagged torque acting on the arm lies strictly inside.
  for (const json& v : trace["channels"]["tau_cmd1"]) {
    EXPECT_EQ(std::abs(v.get<double>()), 100.0);
  }
  double inside = 0.0;
  for (const json& v : trace["channels"]["tau1"]) inside = std::max(inside, std::abs(v.get<double>()));
  EXPECT_LT(inside, 100.0);

  const HttpResponse csv = http(port(), "GET", "/v1/jobs/" + id + "/trace?format=csv");
  ASSERT_EQ(csv.status, 200);
  const std::string header = csv.body.substr(0, csv.body.find('\n'));
  EXPECT_TRUE(header.ends_with(",yd_m,tau_cmd1_N_m,tau_cmd2_N_m,q1_meas_rad,q2_meas_rad,"
                               "dq1_meas_rad_per_s,dq2_meas_rad_per_s"))
      << header;

  // Both joints predicted; the metrics of the command beside those of the applied torque.
  const json& p = job["chattering_prediction"];
  ASSERT_TRUE(p["joints"][0].is_object()) << p.dump();
  ASSERT_TRUE(p["joints"][1].is_object()) << p.dump();
  EXPECT_GT(p["joints"][0]["frequency"].get<double>(), 10.0);
  EXPECT_TRUE(p["reason"].is_null());
  const json& m = job["metrics"];
  EXPECT_GT(m["torque_variation_cmd"].get<double>(), m["torque_variation"].get<double>())
      << "the lag smooths what the arm receives";
  EXPECT_EQ(job["units"]["torque_variation_cmd"], "N·m/s");
  // The sufficient condition knows it assumed an ideal actuator.
  ASSERT_TRUE(job["bounds"].contains("assumes")) << job["bounds"].dump();
  const json bounds = body_json(http(port(), "POST", "/v1/bounds",
                                     R"({"actuator": {"time_constant": [0.005, 0.005]}})"));
  EXPECT_TRUE(bounds["assumes"].is_string()) << bounds.dump();
  EXPECT_FALSE(body_json(http(port(), "POST", "/v1/bounds", "{}")).contains("assumes"));

  // The plots draw the command beside the applied torque, and the prediction on the spectrum.
  const HttpResponse torques = http(port(), "GET", "/v1/jobs/" + id + "/plots/torques.svg");
  ASSERT_EQ(torques.status, 200);
  EXPECT_NE(torques.body.find("tau_cmd1 (command)"), std::string::npos);
  EXPECT_NE(torques.body.find("tau1 (applied)"), std::string::npos);
  const HttpResponse spectrum = http(port(), "GET", "/v1/jobs/" + id + "/plots/spectrum.svg");
  ASSERT_EQ(spectrum.status, 200);
  EXPECT_NE(spectrum.body.find("predicted"), std::string::npos);
}

TEST_F(MeasuredLoop, AnIdealJobKeepsSeventeenChannelsAndSaysWhyThereIsNoPrediction) {
  const std::string id = submit(port(), R"({"simulation": {"duration": 0.5}})");
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "succeeded");
  EXPECT_EQ(body_json(http(port(), "GET", "/v1/jobs/" + id + "/trace"))["channels"].size(), 17u);
  const HttpResponse refused =
      http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t,tau_cmd1");
  EXPECT_EQ(refused.status, 400) << refused.body;
  EXPECT_EQ(body_json(refused)["errors"][0]["path"], "/channels");
  EXPECT_TRUE(job["chattering_prediction"]["joints"][0].is_null());
  EXPECT_NE(job["chattering_prediction"]["reason"].get<std::string>().find("unit vector"),
            std::string::npos);
  EXPECT_EQ(job["metrics"]["torque_variation_cmd"], job["metrics"]["torque_variation"]);
  EXPECT_FALSE(job["bounds"].contains("assumes"));
}

TEST_F(MeasuredLoop, BadSectionsAreRefusedNamingTheField) {
  const auto path_of = [&](const std::string& body, int status) {
    const HttpResponse r = post_job(port(), body);
    EXPECT_EQ(r.status, status) << body << " -> " << r.body;
    return body_json(r)["errors"][0]["path"].get<std::string>();
  };
  EXPECT_EQ(path_of(R"({"sensor": {"velocity_cutoff": 500}})", 422), "/sensor/velocity_cutoff");
  EXPECT_EQ(path_of(R"({"actuator": {"rate_limit": [10, 10]}})", 422), "/actuator/rate_limit/0");
  EXPECT_EQ(path_of(R"({"actuator": {"delay_periods": 1001}})", 422), "/actuator/delay_periods");
  EXPECT_EQ(path_of(R"({"actuator": {"time_constant": [-1, 0]}})", 422),
            "/actuator/time_constant/0");
  EXPECT_EQ(path_of(R"({"sensor": {"noise": {"q": [1e-4, 0]}}})", 422), "/sensor/noise/seed");
  EXPECT_EQ(path_of(R"({"sensor": {"resolution": [0, -1]}})", 422), "/sensor/resolution/1");
  EXPECT_EQ(path_of(R"({"sensor": {"velocity": "fast"}})", 400), "/sensor/velocity");
}

TEST_F(MeasuredLoop, ASweepPointWithNoiseIsTheJobPostedAloneBitForBit) {
  // Two seeds, simulated in a pair as sweep points; each point's trace (simulated again on
  // demand) against the same job run on its own. The initial velocity is given: a posted job's
  // resolved q_d'(0) is written +0.0 where a point's run starts from the path's -0.0.
  const std::string sweep = submit_sweep(port(), R"({"mode": "grid",
    "base": {"sensor": {"noise": {"q": [1e-4, 1e-4], "dq": [1e-3, 1e-3], "seed": 1}},
             "simulation": {"duration": 0.5, "initial_state": {"dq": [0, 0]}}},
    "vary": {"/sensor/noise/seed": [1, 2]}})");
  ASSERT_EQ(wait_for_sweep(port(), sweep)["status"], "succeeded");
  const std::string alone = submit(port(), R"({"sensor": {"noise": {"q": [1e-4, 1e-4],
    "dq": [1e-3, 1e-3], "seed": 2}},
    "simulation": {"duration": 0.5, "initial_state": {"dq": [0, 0]}}})");
  ASSERT_EQ(wait_for(port(), alone)["status"], "succeeded");
  const HttpResponse point =
      http(port(), "GET", "/v1/sweeps/" + sweep + "/points/1/trace?format=csv");
  const HttpResponse job = http(port(), "GET", "/v1/jobs/" + alone + "/trace?format=csv");
  ASSERT_EQ(point.status, 200) << point.body;
  ASSERT_EQ(job.status, 200);
  EXPECT_TRUE(point.body == job.body) << "the point's trace differs from the job's";
  const HttpResponse other =
      http(port(), "GET", "/v1/sweeps/" + sweep + "/points/0/trace?format=csv");
  EXPECT_FALSE(other.body == job.body) << "another seed, other noise";
  // Each point simulated again once: a repeat (other query, so no response cache) and its
  // plot come from the kept trace.
  const auto resimulations = [&] {
    const std::string text = http(port(), "GET", "/metrics").body;
    const std::string name = "\nsmcsim_point_resimulations_total ";
    const std::size_t at = text.find(name);
    return at == std::string::npos ? -1 : std::stol(text.substr(at + name.size()));
  };
  EXPECT_EQ(resimulations(), 2);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + sweep + "/points/1/trace?every=2").status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + sweep + "/points/1/plots/torques.svg").status,
            200);
  EXPECT_EQ(resimulations(), 2);
}

TEST(MeasuredLoopRetention, AnEvictedNoisyTraceSimulatedAgainIsTheStoredOne) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--trace-retention", "1"});
  const int port = server.port();
  const std::string first = submit(port, kRealArm);
  ASSERT_EQ(wait_for(port, first)["status"], "succeeded");
  // ?every=1: the later request, which has none, must not find this answer in the cache.
  const HttpResponse stored = http(port, "GET", "/v1/jobs/" + first + "/trace?format=csv&every=1");
  ASSERT_EQ(stored.status, 200);
  EXPECT_EQ(stored.header("x-trace-resimulated"), "");
  // Fillers past the 1 MiB cap evict the oldest trace first.
  std::vector<std::string> ids;
  for (int i = 0; i < 24; ++i) ids.push_back(submit(port, kRealArm));
  for (const std::string& id : ids) ASSERT_EQ(wait_for(port, id)["status"], "succeeded");
  const HttpResponse again = http(port, "GET", "/v1/jobs/" + first + "/trace?format=csv");
  ASSERT_EQ(again.status, 200);
  ASSERT_EQ(again.header("x-trace-resimulated"), "true") << "the filler did not evict it";
  EXPECT_EQ(again.header("x-trace-differs"), "");
  EXPECT_TRUE(again.body == stored.body) << "the trace simulated again differs";
}

TEST(MeasuredLoopRestart, ANoisyJobRunAgainAfterKill9IsTheUninterruptedRunBitForBit) {
  // 2e6 RK4 steps: seconds in the sanitizer builds, so that the kill finds it running.
  const std::string body = R"({"name": "noisy, killed",
    "actuator": {"time_constant": [0.005, 0.005]},
    "sensor": {"resolution": [1e-4, 1e-4], "velocity": "difference", "velocity_cutoff": 100,
               "noise": {"q": [1e-5, 1e-5], "seed": 21}},
    "simulation": {"duration": 20, "substeps": 100, "record_every": 10}})";
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  std::string killed;
  {
    ServerProcess server({"--db", db, "--workers", "1"});
    killed = submit(server.port(), body);
    ASSERT_TRUE(wait_until([&] { return get_job(server.port(), killed)["progress"] > 0.0; }));
    ASSERT_EQ(get_job(server.port(), killed)["status"], "running") << "it ended before the kill";
    EXPECT_EQ(server.stop(SIGKILL), 128 + SIGKILL);
  }
  ServerProcess restarted({"--db", db, "--workers", "2"});
  const std::string fresh = submit(restarted.port(), body);
  const json a = wait_for(restarted.port(), killed, {"succeeded", "failed", "canceled"}, std::chrono::seconds(300));
  const json b = wait_for(restarted.port(), fresh, {"succeeded", "failed", "canceled"}, std::chrono::seconds(300));
  ASSERT_EQ(a["status"], "succeeded") << a.dump();
  ASSERT_EQ(b["status"], "succeeded") << b.dump();
  // The metrics are over every sample: one differing bit anywhere would show in them.
  EXPECT_EQ(a["metrics"].dump(), b["metrics"].dump());
  const auto csv = [&](const std::string& id) {
    return http(restarted.port(), "GET", "/v1/jobs/" + id + "/trace?format=csv&every=50").body;
  };
  EXPECT_TRUE(csv(killed) == csv(fresh)) << "the run after the kill differs from a fresh one";
}

}  // namespace
}  // namespace smcsim::testing
