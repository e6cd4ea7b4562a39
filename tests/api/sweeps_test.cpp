// Sweeps over HTTP: the three modes end to end, points as JSON and CSV, re-simulated point
// traces, every sweep plot kind, fairness with single jobs, cancellation, restart, auth.
#include <gtest/gtest.h>

#include <charconv>
#include <csignal>
#include <cstdlib>
#include <fstream>

#include "api_util.hpp"
#include "svg_check.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

// The quick job's base (500 control periods): sweeps of it finish in seconds under sanitizers.
const std::string kQuickBase =
    R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})";

class SweepsApi : public ::testing::Test {
 protected:
  TempDir dir_;
  ServerProcess server_{{"--db", dir_.path() + "/smcsim.db"}};
  int port() const { return server_.port(); }
};

TEST_F(SweepsApi, SearchFindsTheSmallestTau0ThatTracksAndItIsBelowTheBound) {
  // The paper's circle: how much tau0 does it really need for 5 mm RMS tip error?
  const std::string id = submit_sweep(port(), R"({"name": "tau0 needed", "mode": "search",
      "param": "/controller/tau0", "range": [10, 200], "metric": "rms_ee_error",
      "target": 0.005, "tolerance": 0.01})");
  const json sweep = wait_for_sweep(port(), id);
  ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
  const json& result = sweep["result"];
  const double value = result["value"].get<double>();
  EXPECT_LE(result["metric_value"].get<double>(), 0.005);
  EXPECT_EQ(result["evaluations"], sweep["progress"]["done"]);
  // The sufficient bound of eq. 33 (137.5 N·m) is conservative: far less tracks.
  EXPECT_LT(value, result["tau0_min"].get<double>());
  EXPECT_GT(value, 10.0);
  // Every evaluation is kept: hi first, then lo, then the bisection.
  const json points = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points"))["points"];
  ASSERT_EQ(points.size(), result["evaluations"].get<std::size_t>());
  EXPECT_EQ(points[0]["values"]["/controller/tau0"], 200.0);
  EXPECT_EQ(points[1]["values"]["/controller/tau0"], 10.0);
  // A job at the value found meets the target, as a job.
  const std::string job =
      submit(port(), R"({"controller": {"tau0": )" + std::to_string(value) + "}}");
  EXPECT_LE(wait_for(port(), job)["metrics"]["rms_ee_error"].get<double>(), 0.005 * 1.001);
  const HttpResponse plot = http(port(), "GET", "/v1/sweeps/" + id + "/plots/rms_ee_error.svg");
  ASSERT_EQ(plot.status, 200);
  expect_valid_svg(plot.body, "search");
}

// A number as the server's messages print it (smcsim::format_number: six significant digits).
std::string six_digits(double v) {
  char buffer[32];
  const auto [end, ec] =
      std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::general, 6);
  return std::string(buffer, end);
}

TEST_F(SweepsApi, SearchWithABadRangeFailsSayingWhatBothEndsGave) {
  const std::string id = submit_sweep(port(), R"({"mode": "search", "base": )" + kQuickBase +
                                                  R"(, "param": "/controller/tau0",
      "range": [1, 2], "metric": "rms_ee_error", "target": 0.001})");
  const json sweep = wait_for_sweep(port(), id);
  ASSERT_EQ(sweep["status"], "failed");
  const std::string detail = sweep["error"]["detail"].get<std::string>();
  EXPECT_NE(detail.find("neither end of the range meets the target"), std::string::npos)
      << sweep.dump();
  // Both ends were evaluated (hi, then lo) and the middle, and the message gives each value.
  const json points = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points"))["points"];
  ASSERT_EQ(points.size(), 3u);
  for (const json& p : points) {
    const std::string end =
        "/controller/tau0 = " + six_digits(p["values"]["/controller/tau0"].get<double>()) +
        " gives rms_ee_error = " + six_digits(p["metrics"]["rms_ee_error"].get<double>()) +
        " (does not meet it)";
    EXPECT_NE(detail.find(end), std::string::npos) << end << "\n" << detail;
  }
  EXPECT_NE(detail.find("grid"), std::string::npos);
}

TEST_F(SweepsApi, GridPointsAsJsonAndCsvAndPointTracesAreSimulatedAgain) {
  const std::string id = submit_sweep(
      port(), R"({"name": "grid", "mode": "grid", "base": )" + kQuickBase + R"(, "vary": {
      "/controller/tau0": {"from": 10, "to": 100, "steps": 4, "scale": "log"},
      "/controller/c": [[5, 5], [10, 10]]}})");
  const json sweep = wait_for_sweep(port(), id);
  ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
  EXPECT_EQ(sweep["counts"]["succeeded"], 8);
  EXPECT_EQ(sweep["progress"]["total"], 8);
  EXPECT_EQ(sweep["parameters"], json::parse(R"(["/controller/tau0", "/controller/c"])"));

  const HttpResponse csv = http(port(), "GET", "/v1/sweeps/" + id + "/points?format=csv");
  ASSERT_EQ(csv.status, 200);
  EXPECT_EQ(csv.header("content-type"), "text/csv; charset=utf-8");
  const std::string header = csv.body.substr(0, csv.body.find('\n'));
  // Metric columns name their units as the trace's do; a ratio goes by its name alone.
  EXPECT_EQ(header,
            "n,/controller/tau0,/controller/c/0,/controller/c/1,status,chattering_frequency_Hz,"
            "chattering_frequency_cmd_Hz,chattering_power,chattering_power_cmd,"
            "control_energy_N2_m2_s,final_ee_error_m,first_reach_time_s,"
            "max_abs_tau_N_m,max_ee_error_m,max_joint_error_rad,on_manifold_fraction,"
            "reaching_time_s,rms_ee_error_m,rms_joint_error_rad,rms_torque_rate_N_m_per_s,"
            "rms_torque_rate_cmd_N_m_per_s,switching_rate_per_s,torque_variation_N_m_per_s,"
            "torque_variation_cmd_N_m_per_s,error");
  // And the JSON says the unit of every metric and parameter beside them.
  const json listed = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points"));
  for (const json& body : {listed, sweep}) {
    ASSERT_TRUE(body.contains("units")) << body.dump().substr(0, 300);
    const json& units = body["units"];
    EXPECT_EQ(units.value("rms_ee_error", ""), "m") << units.dump();
    EXPECT_EQ(units.value("on_manifold_fraction", ""), "1");
    EXPECT_EQ(units.value("/controller/tau0", ""), "N·m");
    EXPECT_EQ(units.value("/controller/c", ""), "1/s");
  }
  EXPECT_EQ(std::count(csv.body.begin(), csv.body.end(), '\n'), 9);  // header + 8 rows
  EXPECT_NE(csv.body.find("\n1,10,10,10,succeeded,"), std::string::npos) << csv.body;

  const json best = get_sweep(port(), id, "?best=rms_ee_error")["best"];
  ASSERT_TRUE(best.is_object());
  const json points = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points"))["points"];
  for (const json& p : points) {
    EXPECT_GE(p["metrics"]["rms_ee_error"].get<double>(), best["value"].get<double>());
  }
  // A point's trace is simulated again and ends where its metrics say it did.
  const std::string n = std::to_string(best["point"]["n"].get<int>());
  const json trace = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points/" + n + "/trace"));
  ASSERT_EQ(trace["samples"], 501);
  const json& ch = trace["channels"];
  const double ex = ch["xd"].back().get<double>() - ch["x"].back().get<double>();
  const double ey = ch["yd"].back().get<double>() - ch["y"].back().get<double>();
  // The same deterministic run: the final tip error agrees to rounding of the text form.
  EXPECT_NEAR(std::hypot(ex, ey), best["point"]["metrics"]["final_ee_error"].get<double>(), 1e-12);
  const HttpResponse dashboard =
      http(port(), "GET", "/v1/sweeps/" + id + "/points/" + n + "/plots/dashboard.svg");
  ASSERT_EQ(dashboard.status, 200);
  expect_valid_svg(dashboard.body, "point dashboard");
  // Channels in the order asked for, as for a job's trace.
  const HttpResponse some = http(
      port(), "GET", "/v1/sweeps/" + id + "/points/" + n + "/trace?format=csv&channels=tau1,t");
  ASSERT_EQ(some.status, 200);
  EXPECT_EQ(some.body.substr(0, some.body.find('\n')), "tau1_N_m,t_s");  // with their units
  EXPECT_EQ(std::count(some.body.begin(), some.body.end(), '\n'), 502);  // header + 501 samples
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/points/99/trace").status, 404);

  // Two parameters: a heatmap.
  const HttpResponse heatmap =
      http(port(), "GET", "/v1/sweeps/" + id + "/plots/rms_ee_error.svg?scale=log");
  ASSERT_EQ(heatmap.status, 200);
  expect_valid_svg(heatmap.body, "heatmap");
  EXPECT_NE(heatmap.body.find("<rect"), std::string::npos);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/plots/speed.svg").status, 404);
}

// A point with more samples than a re-simulation holds (kHeldResimulationSamples, 20,000) is
// simulated again on every pass of its answer, a block at a time: the same bytes as the job
// with the point's spec serves from the store, for the one-pass CSV and a JSON of a pass per
// channel (four: every channel would be 17 runs, a minute under the sanitizers).
TEST_F(SweepsApi, ALongPointsTraceIsStreamedAsItsJobStoresIt) {
  // 21,001 samples. The initial state is given: a job stores its resolved spec, whose dq(0) is
  // +0 where q_d'(0) is -0, and the two runs would differ in that sign of their first sample.
  const std::string simulation =
      R"("simulation": {"duration": 21, "initial_state": )"
      R"({"q": [0.140170206618635, 0.895664793857865], "dq": [0, 0]}})";
  const std::string id = submit_sweep(port(), R"({"mode": "grid", "base": {)" + simulation +
                                                  R"(}, "vary": {"/controller/tau0": [60]}})");
  ASSERT_EQ(wait_for_sweep(port(), id)["status"], "succeeded");
  const std::string job = submit(port(), "{" + simulation + R"(, "controller": {"tau0": 60}})");
  ASSERT_EQ(wait_for(port(), job)["status"], "succeeded");
  for (const std::string query : {"?format=csv", "?channels=t,q2,tau1,x"}) {
    const HttpResponse point = http(port(), "GET", "/v1/sweeps/" + id + "/points/0/trace" + query);
    const HttpResponse stored = http(port(), "GET", "/v1/jobs/" + job + "/trace" + query);
    ASSERT_EQ(point.status, 200) << query << ": " << point.body.substr(0, 300);
    ASSERT_EQ(stored.status, 200) << query;
    // Above 262,144 values an answer is streamed: every channel here, 4 of them not.
    if (query == "?format=csv") {
      EXPECT_EQ(point.header("transfer-encoding"), "chunked");
    }
    // A JSON answer names its run; the samples are what must agree.
    const auto samples = [&](const std::string& body) {
      return query == "?format=csv" ? body : body.substr(body.find("\"channels\""));
    };
    EXPECT_TRUE(samples(point.body) == samples(stored.body)) << query;
  }
}

// A point that diverged shows what happened before, as a diverged job does: its trace, plots
// and animation from its samples up to the divergence, marked incomplete (it used to be 409).
TEST_F(SweepsApi, ADivergedPointShowsItsSamplesUpToTheDivergenceMarkedIncomplete) {
  const std::string id = submit_sweep(port(), R"({"mode": "grid",
      "base": {"simulation": {"control_period": 0.01}},
      "vary": {"/controller": [
        {"type": "computed_torque", "kp": [1e6, 1e6], "kd": [1e4, 1e4]},
        {"type": "computed_torque"}]}})");
  ASSERT_EQ(wait_for_sweep(port(), id)["status"], "succeeded");
  const json points = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points"))["points"];
  ASSERT_EQ(points.size(), 2u);
  ASSERT_EQ(points[0]["status"], "failed") << points[0].dump();
  ASSERT_EQ(points[1]["status"], "succeeded") << points[1].dump();
  ASSERT_TRUE(points[0].contains("links")) << points[0].dump();
  const std::string base = "/v1/sweeps/" + id + "/points/0";
  const HttpResponse trace = http(port(), "GET", base + "/trace");
  ASSERT_EQ(trace.status, 200) << trace.body.substr(0, 300);
  EXPECT_EQ(trace.header("x-trace-complete"), "false");
  const json t = body_json(trace)["channels"]["t"];
  ASSERT_GT(t.size(), 1u);
  EXPECT_LT(t.back().get<double>(), 5.0) << "it stopped before the end";
  for (const char* link : {"dashboard", "animation"}) {
    const HttpResponse r = http(port(), "GET", points[0]["links"][link].get<std::string>());
    ASSERT_EQ(r.status, 200) << link << ": " << r.body.substr(0, 300);
    EXPECT_EQ(r.header("x-trace-complete"), "false") << link;
    EXPECT_NE(r.body.find("(incomplete: failed at t = "), std::string::npos) << link;
  }
  const HttpResponse plot = http(port(), "GET", base + "/plots/torques.svg");
  ASSERT_EQ(plot.status, 200);
  expect_valid_svg(plot.body, "diverged point torques");
  // The succeeded one is whole.
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/points/1/plots/joints.svg")
                .header("x-trace-complete"),
            "true");
}

TEST_F(SweepsApi, OneParameterGridIsALinePlotWithTau0MinAndRandomModeAHistogram) {
  const std::string grid =
      submit_sweep(port(), R"({"mode": "grid", "base": )" + kQuickBase +
                               R"(, "vary": {"/controller/tau0": [20, 50, 150]}})");
  const std::string random = R"({"mode": "random", "base": )" + kQuickBase +
                             R"(, "samples": 12, "seed": 3, "draw": {
      "/plant/payload": {"uniform": [0, 2]}, "/disturbance/constant": {"normal": [[0, 0], [2, 2]]}}})";
  const std::string first = submit_sweep(port(), random);
  const std::string second = submit_sweep(port(), random);
  ASSERT_EQ(wait_for_sweep(port(), grid)["status"], "succeeded");
  ASSERT_EQ(wait_for_sweep(port(), first)["status"], "succeeded");
  ASSERT_EQ(wait_for_sweep(port(), second)["status"], "succeeded");
  const HttpResponse line = http(port(), "GET", "/v1/sweeps/" + grid + "/plots/max_abs_tau.svg");
  ASSERT_EQ(line.status, 200);
  expect_valid_svg(line.body, "line");
  EXPECT_NE(line.body.find("tau0_min"), std::string::npos);
  EXPECT_FALSE(line.header("etag").empty());  // finished: immutable
  const HttpResponse histogram =
      http(port(), "GET", "/v1/sweeps/" + first + "/plots/rms_ee_error.svg");
  ASSERT_EQ(histogram.status, 200);
  expect_valid_svg(histogram.body, "histogram");
  // The same seed gives the same points and the same metrics.
  const json a = body_json(http(port(), "GET", "/v1/sweeps/" + first + "/points"))["points"];
  const json b = body_json(http(port(), "GET", "/v1/sweeps/" + second + "/points"))["points"];
  ASSERT_EQ(a.size(), 12u);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i]["values"], b[i]["values"]) << i;
}

TEST_F(SweepsApi, ASingleJobIsNotStarvedByABigSweepWhichThenCancels) {
  const std::string sweep = submit_sweep(
      port(), R"({"mode": "grid", "base": )" + kQuickBase +
                  R"(, "vary": {"/controller/tau0": {"from": 10, "to": 100, "steps": 2000}}})");
  wait_until([&] { return get_sweep(port(), sweep)["progress"]["done"].get<int>() >= 4; });
  const std::string job = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), job)["status"], "succeeded");
  // Finished while the sweep still had most of its points ahead of it: interleaved, not queued
  // behind 2,000 points.
  const json during = get_sweep(port(), sweep);
  ASSERT_EQ(during["status"], "running");
  EXPECT_LT(during["progress"]["done"].get<int>(), 1000) << during["progress"].dump();

  const HttpResponse cancel = http(port(), "DELETE", "/v1/sweeps/" + sweep);
  EXPECT_TRUE(cancel.status == 200 || cancel.status == 202) << cancel.status;
  const json canceled = wait_for_sweep(port(), sweep);
  EXPECT_EQ(canceled["status"], "canceled");
  wait_until([&] { return get_sweep(port(), sweep)["counts"]["running"] == 0; });
  const json counts = get_sweep(port(), sweep)["counts"];
  EXPECT_EQ(counts["queued"], 0);
  EXPECT_GT(counts["canceled"].get<int>(), 900);
  // Canceled means canceled: nothing more runs.
  const int done = counts["succeeded"].get<int>();
  EXPECT_EQ(submit(port(), kQuickJob).size(), 32u);
  EXPECT_EQ(get_sweep(port(), sweep)["counts"]["succeeded"].get<int>(), done);
  // A finished sweep is deleted with its points.
  EXPECT_EQ(http(port(), "DELETE", "/v1/sweeps/" + sweep).status, 204);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + sweep).status, 404);
}

TEST_F(SweepsApi, IdempotencyKeyReplaysTheSameSweepAndRejectsAnotherBody) {
  const std::string body =
      R"({"mode": "grid", "base": )" + kQuickBase + R"(, "vary": {"/controller/tau0": [20, 50]}})";
  const std::string id = submit_sweep(port(), body, {{"Idempotency-Key", "k1"}});
  const HttpResponse again = http(port(), "POST", "/v1/sweeps", body, {{"Idempotency-Key", "k1"}});
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(body_json(again)["id"], id);
  EXPECT_EQ(again.header("location"), "/v1/sweeps/" + id);
  const HttpResponse other =
      http(port(), "POST", "/v1/sweeps", R"({"mode": "grid", "vary": {"/controller/tau0": [30]}})",
           {{"Idempotency-Key", "k1"}});
  EXPECT_EQ(other.status, 422);
  EXPECT_EQ(wait_for_sweep(port(), id)["counts"]["succeeded"], 2);  // ran once, not twice
  EXPECT_EQ(body_json(http(port(), "GET", "/v1/sweeps"))["sweeps"].size(), 1u);
}

TEST_F(SweepsApi, BadRequestsAreProblemsWithPointers) {
  HttpResponse r = http(port(), "POST", "/v1/sweeps",
                        R"({"mode": "grid", "vary": {"/controller/tau0": [50, -1]}})");
  ASSERT_EQ(r.status, 422);
  EXPECT_EQ(r.header("content-type"), "application/problem+json");
  EXPECT_EQ(body_json(r)["errors"][0]["path"], "/vary/~1controller~1tau0");
  r = http(port(), "POST", "/v1/sweeps", R"({"mode": "grid", "vary": {"/controller/tau0":
      {"from": 1, "to": 2, "steps": 101}, "/plant/payload": {"from": 0, "to": 1, "steps": 100}}})");
  EXPECT_EQ(r.status, 422);
  EXPECT_NE(body_json(r)["detail"].get<std::string>().find("10100"), std::string::npos);
  EXPECT_EQ(http(port(), "POST", "/v1/sweeps", R"({"mode": "sideways"})").status, 400);
  EXPECT_EQ(http(port(), "POST", "/v1/sweeps", "{").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/0123456789abcdef0123456789abcdef").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/%27%3B%20DROP%20TABLE%20sweeps%3B%20--").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps").status, 200);
}

TEST(SweepsApiRestart, AnAcceptedSweepSurvivesKill9AndFinishesAfterRestart) {
  TempDir dir;
  const std::vector<std::string> args = {"--db", dir.path() + "/smcsim.db"};
  std::string id;
  {
    ServerProcess server(args);
    id =
        submit_sweep(server.port(),
                     R"({"mode": "grid", "base": )" + kQuickBase +
                         R"(, "vary": {"/controller/tau0": {"from": 20, "to": 80, "steps": 600}}})");
    wait_until([&] { return get_sweep(server.port(), id)["progress"]["done"].get<int>() >= 2; });
    // Killed with most of it ahead (600 points: seconds even in the -O1 sanitizer builds; 60
    // could all be done within a few polls), so the restart has something to resume.
    ASSERT_EQ(get_sweep(server.port(), id)["status"], "running");
    EXPECT_EQ(server.stop(SIGKILL), 128 + SIGKILL);
  }
  ServerProcess server(args);
  const json sweep = wait_for_sweep(server.port(), id);
  EXPECT_EQ(sweep["status"], "succeeded");
  EXPECT_EQ(sweep["counts"]["succeeded"], 600);
}

TEST(SweepsApiWithToken, PostAndDeleteNeedTheToken) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--token", "s3cret"});
  const std::string body =
      R"({"mode": "grid", "base": )" + kQuickBase + R"(, "vary": {"/controller/tau0": [50]}})";
  EXPECT_EQ(http(server.port(), "POST", "/v1/sweeps", body).status, 401);
  const std::string id = submit_sweep(server.port(), body, {{"Authorization", "Bearer s3cret"}});
  EXPECT_EQ(http(server.port(), "DELETE", "/v1/sweeps/" + id).status, 401);
  EXPECT_EQ(http(server.port(), "GET", "/v1/sweeps/" + id).status, 200);
}

}  // namespace
}  // namespace smcsim::testing
