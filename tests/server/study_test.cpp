// Design studies without simulating: the optimize spec, the planner's determinism and replay,
// feasibility, aggregation and the Pareto front, on synthetic metrics whose optimum is known.
#include "sweeps/study.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "api/problem.hpp"
#include "sweeps/sweep_spec.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

std::string study_body(const std::string& algorithm, const std::string& objectives,
                       int budget = 200, const std::string& extra = "") {
  return R"({"mode": "optimize", "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
    "vary": {"/controller/tau0": {"from": 10, "to": 300, "scale": "log"},
             "/controller/c/0": {"from": 1, "to": 40}},
    "objectives": )" +
         objectives + R"(, "algorithm": )" + algorithm + R"(, "budget": )" +
         std::to_string(budget) + extra + "}";
}

// A smooth bowl with its minimum at tau0 = 60, c1 = 12 (rms_ee_error), and a second
// objective that grows with tau0 (torque_variation): a known trade-off.
json synthetic_metrics(const std::vector<double>& v) {
  const double a = std::log(v[0] / 60.0), b = (v[1] - 12.0) / 10.0;
  return {
      {"rms_ee_error", 0.001 + a * a + b * b}, {"torque_variation", v[0]}, {"max_abs_tau", v[0]}};
}

// Runs a study to the end the way the runner does: each batch evaluated, then handed back.
std::vector<DesignEvaluation> run_study(const SweepSpec& spec, StudyPlanner& planner,
                                        std::vector<DesignEvaluation> evaluations = {}) {
  std::vector<DesignEvaluation> fresh = evaluations;
  while (true) {
    const StudyStep step = planner.next(fresh);
    fresh.clear();
    if (step.kind == StudyStep::Kind::kDone) break;
    for (const std::vector<double>& design : step.designs) {
      fresh.push_back({design, synthetic_metrics(design)});
      evaluations.push_back(fresh.back());
    }
  }
  (void)spec;
  return evaluations;
}

TEST(StudySpec, DefaultsResolveAutoAndNormalizeTheRequest) {
  const SweepSpec one = parse_sweep_spec_text(study_body("{}", R"([{"metric": "rms_ee_error"}])"));
  EXPECT_EQ(one.mode, SweepMode::kOptimize);
  EXPECT_EQ(one.algorithm.name, AlgorithmSpec::Name::kCmaes);
  EXPECT_EQ(one.algorithm.population, 16);
  EXPECT_EQ(one.total_points(), 200);
  EXPECT_TRUE(one.parameters[0].log_scale);
  const SweepSpec two = parse_sweep_spec_text(
      study_body("{}", R"([{"metric": "torque_variation"}, {"metric": "rms_ee_error"}])"));
  EXPECT_EQ(two.algorithm.name, AlgorithmSpec::Name::kNsga2);
  // The stored form parses to the same study.
  const SweepSpec again = parse_sweep_spec_text(two.request, false);
  EXPECT_EQ(again.request, two.request);
  EXPECT_EQ(again.objectives, two.objectives);
}

TEST(StudySpec, RobustSamplesDivideTheBudgetAndDrawTheSameForEveryDesign) {
  const SweepSpec spec = parse_sweep_spec_text(study_body(
      "{}", R"([{"metric": "rms_ee_error"}])", 160,
      R"(, "robust": {"samples": 8, "seed": 3, "draw": {"/plant/payload": {"uniform": [0, 2]}}, "aggregate": "p90"})"));
  EXPECT_EQ(spec.simulations_per_point(), 8);
  EXPECT_EQ(spec.total_points(), 20);
  const std::vector<json> draws = robust_draws(spec);
  ASSERT_EQ(draws.size(), 8u);
  EXPECT_EQ(draws, robust_draws(spec));
  for (const json& d : draws) {
    EXPECT_GE(d[0].get<double>(), 0.0);
    EXPECT_LE(d[0].get<double>(), 2.0);
  }
  const std::vector<JobSpec> jobs = design_jobs(spec, json::array({50.0, 10.0}), draws);
  ASSERT_EQ(jobs.size(), 8u);
  EXPECT_EQ(jobs[3].scenario.payload, draws[3][0].get<double>());
  EXPECT_EQ(std::get<UnitVector>(jobs[3].scenario.controller).tau0, 50.0);
}

TEST(StudySpec, ErrorsNameTheirField) {
  const auto error_of = [](const std::string& body) -> std::pair<int, std::string> {
    try {
      parse_sweep_spec_text(body);
    } catch (const ApiError& e) {
      return {e.status(), e.errors().empty() ? "" : e.errors().front().path};
    }
    return {0, ""};
  };
  const std::string one = R"([{"metric": "rms_ee_error"}])";
  EXPECT_EQ(error_of(study_body(R"({"name": "nsga2"})", one)),
            (std::pair<int, std::string>{422, "/algorithm/name"}));
  EXPECT_EQ(error_of(study_body(R"({"name": "pso", "population": 8})",
                                R"([{"metric": "rms_ee_error"}, {"metric": "max_abs_tau"}])")),
            (std::pair<int, std::string>{422, "/algorithm/name"}));
  EXPECT_EQ(error_of(study_body(R"({"name": "cmaes", "population": 4})", one)),
            (std::pair<int, std::string>{422, "/algorithm/population"}));
  EXPECT_EQ(error_of(study_body(R"({"population": 10})",
                                R"([{"metric": "rms_ee_error"}, {"metric": "max_abs_tau"}])")),
            (std::pair<int, std::string>{422, "/algorithm/population"}));
  EXPECT_EQ(error_of(study_body("{}", one, 10)), (std::pair<int, std::string>{422, "/budget"}));
  EXPECT_EQ(error_of(study_body("{}", one, 100001)), (std::pair<int, std::string>{422, "/budget"}));
  EXPECT_EQ(error_of(study_body("{}", R"([{"metric": "rms_ee_eror"}])")),
            (std::pair<int, std::string>{400, "/objectives/0/metric"}));
  EXPECT_EQ(error_of(study_body("{}", one, 200, R"(, "constraints": [{"metric": "max_abs_tau"}])")),
            (std::pair<int, std::string>{400, "/constraints/0"}));
  EXPECT_EQ(error_of(study_body("{}", one, 200, R"(, "budjet": 3)")),
            (std::pair<int, std::string>{400, "/budjet"}));
  EXPECT_EQ(
      error_of(study_body(
          "{}", one, 200,
          R"(, "robust": {"samples": 2, "draw": {"/controller/tau0": {"uniform": [1, 2]}}})")),
      (std::pair<int, std::string>{422, "/robust/draw/~1controller~1tau0"}));
  // A box whose end is no valid job, a log scale from 0, a field that is not a number.
  EXPECT_EQ(error_of(R"({"mode": "optimize", "vary": {"/controller/tau0": {"from": -5, "to": 5}},
      "objectives": [{"metric": "rms_ee_error"}], "budget": 100})"),
            (std::pair<int, std::string>{422, "/vary/~1controller~1tau0"}));
  EXPECT_EQ(
      error_of(
          R"({"mode": "optimize", "vary": {"/controller/boundary_layer": {"from": 0, "to": 1, "scale": "log"}},
      "objectives": [{"metric": "rms_ee_error"}], "budget": 100})"),
      (std::pair<int, std::string>{422, "/vary/~1controller~1boundary_layer"}));
  EXPECT_EQ(error_of(R"({"mode": "optimize", "vary": {"/controller/c": {"from": 1, "to": 5}},
      "objectives": [{"metric": "rms_ee_error"}], "budget": 100})"),
            (std::pair<int, std::string>{422, "/vary/~1controller~1c"}));
  EXPECT_EQ(error_of(R"({"mode": "optimize", "vary": {"/simulation/substeps": {"from": 1, "to": 8}},
      "objectives": [{"metric": "rms_ee_error"}], "budget": 100})"),
            (std::pair<int, std::string>{422, "/vary/~1simulation~1substeps"}));
}

TEST(StudyPlanner, EachAlgorithmStaysWithinTheBudgetAndImproves) {
  for (const std::string algorithm :
       {R"({"name": "cmaes", "seed": 5})", R"({"name": "pso", "seed": 5})"}) {
    const auto spec = std::make_shared<const SweepSpec>(
        parse_sweep_spec_text(study_body(algorithm, R"([{"metric": "rms_ee_error"}])", 320)));
    StudyPlanner planner(spec);
    const std::vector<DesignEvaluation> all = run_study(*spec, planner);
    ASSERT_LE(all.size(), 320u) << algorithm;
    ASSERT_GE(all.size(), 32u) << algorithm;
    for (const DesignEvaluation& e : all) {
      EXPECT_GE(e.values[0], 10.0);
      EXPECT_LE(e.values[0], 300.0);
      EXPECT_GE(e.values[1], 1.0);
      EXPECT_LE(e.values[1], 40.0);
    }
    const json result = summarize_study(*spec, all);
    // The bowl's minimum is 0.001 at (60, 12): a random start is ~0.5 above it.
    EXPECT_LT(result["best"]["metrics"]["rms_ee_error"].get<double>(), 0.02) << algorithm;
    EXPECT_EQ(result["feasible"], all.size());
  }
}

TEST(StudyPlanner, ReplayingStoredEvaluationsIsTheSameComputation) {
  const auto spec = std::make_shared<const SweepSpec>(parse_sweep_spec_text(study_body(
      R"({"seed": 7})", R"([{"metric": "rms_ee_error"}, {"metric": "torque_variation"}])", 400)));
  StudyPlanner uninterrupted(spec);
  const std::vector<DesignEvaluation> all = run_study(*spec, uninterrupted);
  ASSERT_EQ(all.size(), 400u);  // NSGA-II has no stopping criterion: the whole budget
  // Interrupted after 5 generations (a kill -9): a new planner fed those goes on identically.
  const std::vector<DesignEvaluation> first(all.begin(), all.begin() + 80);
  StudyPlanner resumed(spec);
  const std::vector<DesignEvaluation> again = run_study(*spec, resumed, first);
  ASSERT_EQ(again.size(), all.size());
  for (std::size_t i = 0; i < all.size(); ++i) EXPECT_EQ(again[i].values, all[i].values) << i;
  // And the pure form agrees with the incremental one at a generation boundary.
  const StudyStep step = plan_study(*spec, first);
  ASSERT_EQ(step.kind, StudyStep::Kind::kEvaluate);
  ASSERT_EQ(step.designs.size(), 16u);
  for (std::size_t i = 0; i < 16; ++i) EXPECT_EQ(step.designs[i], all[80 + i].values);
  EXPECT_EQ(summarize_study(*spec, again), summarize_study(*spec, all));
}

TEST(StudyPlanner, RefusesEvaluationsItDidNotAskFor) {
  const auto spec = std::make_shared<const SweepSpec>(
      parse_sweep_spec_text(study_body("{}", R"([{"metric": "rms_ee_error"}])")));
  StudyPlanner planner(spec);
  std::vector<DesignEvaluation> all = run_study(*spec, planner);
  all[3].values[0] += 1e-9;
  EXPECT_THROW(plan_study(*spec, all), std::logic_error);
  // A partial generation is refused too.
  const std::vector<DesignEvaluation> part(all.begin(), all.begin() + 5);
  EXPECT_THROW(plan_study(*spec, part), std::logic_error);
}

TEST(StudyPlanner, TheBudgetCutsTheLastGeneration) {
  const auto spec = std::make_shared<const SweepSpec>(parse_sweep_spec_text(
      study_body(R"({"name": "pso", "population": 10})", R"([{"metric": "rms_ee_error"}])", 25)));
  StudyPlanner planner(spec);
  EXPECT_EQ(run_study(*spec, planner).size(), 25u);
}

TEST(StudyScore, ConstraintsFailuresAndMissingMetricsMakeADesignInfeasible) {
  const SweepSpec spec = parse_sweep_spec_text(study_body(
      "{}", R"([{"metric": "torque_variation"}])", 200,
      R"(, "constraints": [{"metric": "rms_ee_error", "max": 0.002}, {"metric": "max_abs_tau", "min": 20, "max": 120}])"));
  const auto score = [&](const std::optional<json>& metrics) {
    return score_design(spec, DesignEvaluation{{50.0, 10.0}, metrics});
  };
  DesignScore s =
      score(json{{"rms_ee_error", 0.001}, {"max_abs_tau", 50.0}, {"torque_variation", 7.0}});
  EXPECT_TRUE(s.feasible);
  EXPECT_EQ(s.objectives, std::vector<double>{7.0});
  s = score(json{{"rms_ee_error", 0.003}, {"max_abs_tau", 130.0}, {"torque_variation", 7.0}});
  EXPECT_FALSE(s.feasible);
  EXPECT_NEAR(s.violation, 0.5 + 10.0 / 120.0, 1e-12);  // relative excess over each limit
  s = score(json{{"rms_ee_error", 0.001}, {"max_abs_tau", 10.0}, {"torque_variation", 7.0}});
  EXPECT_NEAR(s.violation, 0.5, 1e-12);
  EXPECT_FALSE(score(std::nullopt).feasible);  // a failed or diverged design
  EXPECT_FALSE(
      score(json{{"rms_ee_error", 0.001}, {"max_abs_tau", 50.0}, {"torque_variation", nullptr}})
          .feasible);
}

TEST(StudyScore, AggregatesAreMaxMeanAndInterpolatedP90) {
  const auto spec_with = [](const std::string& aggregate) {
    return parse_sweep_spec_text(study_body(
        "{}", R"([{"metric": "rms_ee_error"}])", 160,
        R"(, "robust": {"samples": 5, "draw": {"/plant/payload": {"uniform": [0, 2]}}, "aggregate": ")" +
            aggregate + R"("})"));
  };
  std::vector<json> samples;
  for (const double v : {3.0, 1.0, 4.0, 1.5, 9.0})
    samples.push_back({{"rms_ee_error", v}, {"reaching_time", v}});
  samples[2]["reaching_time"] = nullptr;
  EXPECT_EQ(aggregate_metrics(spec_with("max"), samples)["rms_ee_error"], 9.0);
  EXPECT_DOUBLE_EQ(aggregate_metrics(spec_with("mean"), samples)["rms_ee_error"].get<double>(),
                   18.5 / 5);
  // Sorted 1, 1.5, 3, 4, 9: position 0.9 * 4 = 3.6 lies 0.6 of the way from 4 to 9.
  EXPECT_DOUBLE_EQ(aggregate_metrics(spec_with("p90"), samples)["rms_ee_error"].get<double>(), 7.0);
  EXPECT_TRUE(aggregate_metrics(spec_with("max"), samples)["reaching_time"].is_null());
}

TEST(StudyScore, TheParetoFrontIsTheNonDominatedFeasibleSet) {
  std::vector<DesignScore> scores = {{true, {1, 5}, 0}, {true, {2, 2}, 0}, {true, {3, 3}, 0},
                                     {false, {}, 1.0},  {true, {5, 1}, 0}, {true, {2, 2}, 0}};
  EXPECT_EQ(pareto_front(scores), (std::vector<std::size_t>{0, 1, 4}));  // 5 repeats 1
}

}  // namespace
}  // namespace smcsim::server
