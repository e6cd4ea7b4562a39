// Design studies (optimize mode) over HTTP: a study end to end, determinism across worker
// counts, kill -9 resume, fairness with a single job, infeasible and diverging designs, robust
// samples, plots, cancellation and admission bounds.
#include <gtest/gtest.h>

#include <csignal>
#include <cstdlib>
#include <fstream>

#include "api_util.hpp"
#include "svg_check.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

// 500 control periods a simulation (the first quarter of a 2 s circle): a 64-simulation study
// takes seconds under sanitizers.
const std::string kQuickBase = R"({"trajectory": {"period": 2}, "simulation": {"duration": 0.5}})";

std::string study(const std::string& algorithm, int budget, const std::string& extra = "") {
  return R"({"mode": "optimize", "name": "tune", "base": )" + kQuickBase + R"(,
    "vary": {"/controller/tau0": {"from": 20, "to": 2000, "scale": "log"},
             "/controller/c/0": {"from": 1, "to": 40},
             "/controller/boundary_layer": {"from": 0, "to": 0.5}},
    "objectives": [{"metric": "torque_variation"}],
    "constraints": [{"metric": "rms_ee_error", "max": 0.01}],
    "algorithm": )" +
         algorithm + R"(, "budget": )" + std::to_string(budget) + extra + "}";
}

const std::string kRobust =
    R"(, "robust": {"samples": 3, "seed": 3, "draw": {"/plant/payload": {"uniform": [0, 2]}}})";

// Every point's values and metrics: what must not depend on workers or interruptions.
json evaluations(int port, const std::string& id) {
  json out = json::array();
  const json points = body_json(http(port, "GET", "/v1/sweeps/" + id + "/points"));
  for (const json& p : points["points"]) {
    out.push_back({p["n"], p["values"], p["status"], p["metrics"]});
  }
  return out;
}

class StudiesApi : public ::testing::Test {
 protected:
  TempDir dir_;
  ServerProcess server_{{"--db", dir_.path() + "/smcsim.db"}};
  int port() const { return server_.port(); }
};

TEST_F(StudiesApi, AStudyFindsTheBestFeasibleDesignWithinItsBoxAndBudget) {
  const std::string id =
      submit_sweep(port(), study(R"({"name": "cmaes", "population": 8, "seed": 2})", 64));
  const json sweep = wait_for_sweep(port(), id, std::chrono::seconds(240));
  ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
  EXPECT_EQ(sweep["progress"]["done"], sweep["result"]["simulations"]);
  const json& result = sweep["result"];
  EXPECT_EQ(result["algorithm"], "cmaes");
  EXPECT_LE(result["evaluations"].get<int>(), 64);
  EXPECT_GE(result["evaluations"].get<int>(), 8);
  // The result agrees with the points: feasible count and the least objective among them.
  int feasible = 0;
  double best = INFINITY;
  std::int64_t best_n = -1;
  const json points = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points"));
  for (const json& p : points["points"]) {
    const double tau0 = p["values"]["/controller/tau0"];
    EXPECT_GE(tau0, 20.0);
    EXPECT_LE(tau0, 2000.0);
    if (p["status"] != "succeeded") continue;
    if (p["metrics"]["rms_ee_error"].get<double>() > 0.01) continue;
    ++feasible;
    if (p["metrics"]["torque_variation"].get<double>() < best) {
      best = p["metrics"]["torque_variation"];
      best_n = p["n"];
    }
  }
  EXPECT_EQ(result["feasible"], feasible);
  ASSERT_GT(feasible, 0) << result.dump();
  EXPECT_EQ(result["best"]["n"], best_n);
  EXPECT_EQ(result["best"]["objectives"][0].get<double>(), best);
  // The best design's trace (its nominal plant) is simulated again on demand.
  const HttpResponse trace =
      http(port(), "GET",
           "/v1/sweeps/" + id + "/points/" + std::to_string(best_n) + "/trace?channels=t,tau1");
  EXPECT_EQ(trace.status, 200);
  // Every study plot renders, and is immutable once the study is over.
  for (const std::string plot : {"convergence", "pareto", "designs", "rms_ee_error"}) {
    const HttpResponse r = http(port(), "GET", "/v1/sweeps/" + id + "/plots/" + plot + ".svg");
    ASSERT_EQ(r.status, 200) << plot << r.body;
    expect_valid_svg(r.body, plot);
    EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/plots/" + plot + ".svg", "",
                   {{"If-None-Match", r.header("etag")}})
                  .status,
              304)
        << plot;
  }
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/plots/pareto.svg?color=/nope").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/plots/sideways.svg").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/sweeps/" + id + "/points/0/samples").status,
            404);  // not robust
  const HttpResponse csv = http(port(), "GET", "/v1/sweeps/" + id + "/points?format=csv");
  EXPECT_EQ(
      csv.body.rfind("n,/controller/tau0,/controller/c/0,/controller/boundary_layer,status", 0),
      0u);
}

TEST(StudiesDeterminism, OneAndTwoWorkersAndAKill9ResumeGiveTheSameStudy) {
  const std::string two_objectives = R"({"mode": "optimize", "base": )" + kQuickBase + R"(,
    "vary": {"/controller/tau0": {"from": 20, "to": 2000, "scale": "log"},
             "/controller/c/0": {"from": 1, "to": 40}},
    "objectives": [{"metric": "torque_variation"}, {"metric": "rms_ee_error"}],
    "algorithm": {"name": "nsga2", "population": 8, "seed": 4}, "budget": 48})";
  json reference, reference_result;
  for (const int workers : {1, 2}) {
    TempDir dir;
    ServerProcess server({"--db", dir.path() + "/smcsim.db", "--workers", std::to_string(workers)});
    const std::string id = submit_sweep(server.port(), two_objectives);
    const json sweep = wait_for_sweep(server.port(), id);
    ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
    const json points = evaluations(server.port(), id);
    EXPECT_EQ(points.size(), 48u);  // NSGA-II runs until the budget is spent
    if (workers == 1) {
      reference = points;
      reference_result = sweep["result"];
    } else {
      EXPECT_EQ(points, reference);
      EXPECT_EQ(sweep["result"], reference_result);
    }
  }
  TempDir dir;
  const std::vector<std::string> args = {"--db", dir.path() + "/smcsim.db"};
  std::string id;
  {
    ServerProcess server(args);
    id = submit_sweep(server.port(), two_objectives);
    // Killed in the middle: after the first generation, before the last.
    wait_until(
        [&] { return get_sweep(server.port(), id)["counts"]["succeeded"].get<int>() >= 12; });
    EXPECT_EQ(server.stop(SIGKILL), 128 + SIGKILL);
  }
  ServerProcess server(args);
  const json sweep = wait_for_sweep(server.port(), id);
  ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
  EXPECT_EQ(evaluations(server.port(), id), reference);
  EXPECT_EQ(sweep["result"], reference_result);
}

TEST_F(StudiesApi, ASingleJobWaitsForAtMostAFewEvaluationsOfARunningStudy) {
  const std::string id = submit_sweep(port(), study(R"({"name": "pso", "population": 8})", 2000));
  wait_until([&] { return get_sweep(port(), id)["progress"]["done"].get<int>() >= 4; });
  const std::string job = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), job)["status"], "succeeded");
  const json during = get_sweep(port(), id);
  ASSERT_EQ(during["status"], "running");
  EXPECT_LT(during["progress"]["done"].get<int>(), 1000);
  const HttpResponse cancel = http(port(), "DELETE", "/v1/sweeps/" + id);
  EXPECT_TRUE(cancel.status == 200 || cancel.status == 202) << cancel.status;
  EXPECT_EQ(wait_for_sweep(port(), id)["status"], "canceled");
}

TEST_F(StudiesApi, DivergingDesignsAreInfeasibleNotACrash) {
  // Computed torque with kp up to 1e9 at Ts = 1 ms is unstable: those designs diverge.
  const std::string id =
      submit_sweep(port(), R"({"mode": "optimize", "base": {"trajectory": {"period": 0.5},
      "simulation": {"duration": 0.5}, "controller": {"type": "computed_torque"}},
    "vary": {"/controller/kp/0": {"from": 10, "to": 1e9, "scale": "log"}},
    "objectives": [{"metric": "rms_ee_error"}], "algorithm": {"population": 8, "seed": 1}, "budget": 32})");
  const json sweep = wait_for_sweep(port(), id, std::chrono::seconds(240));
  ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
  EXPECT_GT(sweep["counts"]["failed"].get<int>(), 0) << sweep["counts"].dump();
  EXPECT_LT(sweep["result"]["feasible"].get<int>(), sweep["result"]["evaluations"].get<int>());
  EXPECT_TRUE(sweep["result"]["best"].is_object());
}

TEST_F(StudiesApi, RobustDesignsAggregateTheirSamplesAndListThem) {
  const std::string id = submit_sweep(port(), study(R"({"population": 5})", 30, kRobust));
  const json sweep = wait_for_sweep(port(), id, std::chrono::seconds(240));
  ASSERT_EQ(sweep["status"], "succeeded") << sweep.dump();
  EXPECT_EQ(sweep["result"]["evaluations"], 10);
  EXPECT_EQ(sweep["result"]["simulations"], 30);
  const json samples = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points/2/samples"));
  ASSERT_EQ(samples["samples"].size(), 3u) << samples.dump();
  EXPECT_EQ(samples["aggregate"], "max");
  double worst = 0.0;
  std::set<double> payloads;
  for (const json& s : samples["samples"]) {
    worst = std::max(worst, s["metrics"]["rms_ee_error"].get<double>());
    payloads.insert(s["draws"]["/plant/payload"].get<double>());
  }
  EXPECT_EQ(samples["metrics"]["rms_ee_error"].get<double>(), worst);
  EXPECT_EQ(payloads.size(), 3u);
  // The same draws for every design.
  const json other = body_json(http(port(), "GET", "/v1/sweeps/" + id + "/points/7/samples"));
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_EQ(other["samples"][k]["draws"], samples["samples"][k]["draws"]);
}

TEST_F(StudiesApi, BadStudiesAreProblemsWithPointers) {
  HttpResponse r = http(port(), "POST", "/v1/sweeps", study(R"({"name": "nsga2"})", 64));
  ASSERT_EQ(r.status, 422);
  EXPECT_EQ(body_json(r)["errors"][0]["path"], "/algorithm/name");
  r = http(port(), "POST", "/v1/sweeps", study("{}", 8));
  ASSERT_EQ(r.status, 422);
  EXPECT_EQ(body_json(r)["errors"][0]["path"], "/budget");
  r = http(port(), "POST", "/v1/sweeps", study(R"({"populaton": 8})", 64));
  ASSERT_EQ(r.status, 400);
  EXPECT_EQ(body_json(r)["errors"][0]["path"], "/algorithm/populaton");
}

TEST(StudiesAdmission, ActiveSweepsAndQueuedSimulationsAreBounded) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--max-active-sweeps", "1",
                        "--max-queued-simulations", "3000"});
  const HttpResponse big = http(server.port(), "POST", "/v1/sweeps", study("{}", 4000));
  EXPECT_EQ(big.status, 503) << big.body;
  EXPECT_FALSE(big.header("retry-after").empty());
  EXPECT_NE(body_json(big)["detail"].get<std::string>().find("--max-queued-simulations"),
            std::string::npos);
  const std::string first = submit_sweep(server.port(), study("{}", 2000));
  const HttpResponse second = http(server.port(), "POST", "/v1/sweeps", study("{}", 64));
  EXPECT_EQ(second.status, 503) << second.body;
  EXPECT_NE(body_json(second)["detail"].get<std::string>().find("--max-active-sweeps"),
            std::string::npos);
  http(server.port(), "DELETE", "/v1/sweeps/" + first);
  EXPECT_EQ(wait_for_sweep(server.port(), first)["status"], "canceled");
  // Once its last running design has stopped there is room again.
  EXPECT_TRUE(wait_until(
      [&] { return http(server.port(), "POST", "/v1/sweeps", study("{}", 64)).status == 202; }));
}

}  // namespace
}  // namespace smcsim::testing
