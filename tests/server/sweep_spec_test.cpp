// Sweep specs: grid expansion, seeded draws, pointer and point validation, the search planner.
#include "sweeps/sweep_spec.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <initializer_list>

#include "api/problem.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

// The status and the first field path of the error a body is rejected with.
std::pair<int, std::string> rejection(const std::string& body) {
  try {
    parse_sweep_spec_text(body);
  } catch (const ApiError& e) {
    return {e.status(), e.errors().empty() ? std::string("<none>") : e.errors().front().path};
  }
  ADD_FAILURE() << "accepted: " << body;
  return {0, ""};
}

std::string rejection_message(const std::string& body) {
  try {
    parse_sweep_spec_text(body);
  } catch (const ApiError& e) {
    return e.what();
  }
  return "";
}

TEST(SweepSpec, GridIsTheCartesianProductWithTheLastParameterFastest) {
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "grid", "vary": {"/controller/tau0": [20, 50],
          "/controller/c": [[5, 5], [10, 10], [20, 20]]}})");
  ASSERT_EQ(spec.total_points(), 6);
  const std::vector<json> points = expand_points(spec);
  ASSERT_EQ(points.size(), 6u);
  EXPECT_EQ(points[0], json::parse("[20, [5, 5]]"));
  EXPECT_EQ(points[1], json::parse("[20, [10, 10]]"));
  EXPECT_EQ(points[2], json::parse("[20, [20, 20]]"));
  EXPECT_EQ(points[3], json::parse("[50, [5, 5]]"));
  EXPECT_EQ(points[5], json::parse("[50, [20, 20]]"));
}

TEST(SweepSpec, ParameterOrderIsTheOrderGivenNotAlphabetical) {
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "grid", "vary": {"/plant/payload": [0, 1], "/controller/tau0": [20, 50]}})");
  ASSERT_EQ(spec.parameters.size(), 2u);
  EXPECT_EQ(spec.parameters[0].pointer, "/plant/payload");
  EXPECT_EQ(expand_points(spec)[1], json::parse("[0, 50]"));
  // The stored text parses back to the same order.
  const SweepSpec again = parse_sweep_spec_text(spec.request, false);
  EXPECT_EQ(again.parameters[0].pointer, "/plant/payload");
  EXPECT_EQ(expand_points(again), expand_points(spec));
}

TEST(SweepSpec, LogRangeIsGeometricWithExactEnds) {
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "grid", "vary": {"/controller/tau0": {"from": 5, "to": 500, "steps": 5, "scale": "log"}}})");
  const std::vector<json> points = expand_points(spec);
  ASSERT_EQ(points.size(), 5u);
  EXPECT_EQ(points.front()[0].get<double>(), 5.0);
  EXPECT_EQ(points.back()[0].get<double>(), 500.0);
  // Each step multiplies by 100^(1/4) = sqrt(10); a few ulps from pow.
  for (std::size_t i = 1; i < points.size(); ++i) {
    EXPECT_NEAR(points[i][0].get<double>() / points[i - 1][0].get<double>(), std::sqrt(10.0),
                1e-12);
  }
  EXPECT_TRUE(spec.parameters[0].log_scale);
  const SweepSpec linear = parse_sweep_spec_text(
      R"({"mode": "grid", "vary": {"/controller/tau0": {"from": 10, "to": 50, "steps": 5}}})");
  EXPECT_EQ(expand_points(linear)[1][0].get<double>(), 20.0);
}

TEST(SweepSpec, PointersMustNameAFieldOfTheJobSpec) {
  EXPECT_EQ(rejection(R"({"mode": "grid", "vary": {"/controller/nope": [1]}})"),
            std::make_pair(422, std::string("/vary/~1controller~1nope")));
  EXPECT_EQ(rejection(R"({"mode": "grid", "vary": {"controller/tau0": [1]}})").first, 422);
  EXPECT_EQ(rejection(R"({"mode": "grid", "vary": {"/controller/c/2": [1]}})").first, 422);
  // A component of an array is a field.
  EXPECT_NO_THROW(
      parse_sweep_spec_text(R"({"mode": "grid", "vary": {"/controller/c/0": [5, 10]}})"));
}

TEST(SweepSpec, AnInvalidPointFailsTheWholeRequestNamingItsValue) {
  const std::string body = R"({"mode": "grid", "vary": {"/controller/tau0": [50, -5]}})";
  EXPECT_EQ(rejection(body), std::make_pair(422, std::string("/vary/~1controller~1tau0")));
  const std::string message = rejection_message(body);
  EXPECT_NE(message.find("point 1"), std::string::npos) << message;
  EXPECT_NE(message.find("-5"), std::string::npos) << message;
  // A radius that leaves the workspace is caught the same way, by the core's reachability check.
  EXPECT_EQ(rejection(R"({"mode": "grid", "vary": {"/trajectory/radius": [0.5, 5]}})").first, 422);
}

TEST(SweepSpec, MoreThanTenThousandPointsIsRejectedWithTheCount) {
  const std::string body =
      R"({"mode": "grid", "vary": {"/controller/tau0": {"from": 1, "to": 100, "steps": 101},
          "/plant/payload": {"from": 0, "to": 1, "steps": 100}}})";
  EXPECT_EQ(rejection(body), std::make_pair(422, std::string("/vary")));
  EXPECT_NE(rejection_message(body).find("10100"), std::string::npos) << rejection_message(body);
}

TEST(SweepSpec, ShapeErrorsAre400WithTheirPointer) {
  EXPECT_EQ(rejection(R"({"vary": {}})"), std::make_pair(400, std::string("/mode")));
  EXPECT_EQ(rejection(R"({"mode": "grid"})"), std::make_pair(400, std::string("/vary")));
  EXPECT_EQ(rejection(R"({"mode": "grid", "vary": {"/controller/tau0": [50]}, "x": 1})"),
            std::make_pair(400, std::string("/x")));
  EXPECT_EQ(
      rejection(
          R"({"mode": "grid", "base": {"robot": {"m1": "a"}}, "vary": {"/controller/tau0": [50]}})"),
      std::make_pair(400, std::string("/base/robot/m1")));
  EXPECT_EQ(
      rejection(
          R"({"mode": "search", "param": "/controller/tau0", "range": [10, 100], "metric": "speed", "target": 1})"),
      std::make_pair(400, std::string("/metric")));
  EXPECT_EQ(
      rejection(
          R"({"mode": "search", "param": "/controller/tau0", "range": [100, 10], "metric": "rms_ee_error", "target": 1})"),
      std::make_pair(422, std::string("/range")));
}

TEST(SweepSpec, RandomDrawsAreReproducibleFromTheSeed) {
  const std::string body =
      R"({"mode": "random", "samples": 50, "seed": 42, "draw": {
          "/plant/payload": {"uniform": [0, 2]},
          "/disturbance/constant": {"normal": [[0, 0], [1, 1]]}}})";
  const std::vector<json> a = expand_points(parse_sweep_spec_text(body));
  const std::vector<json> b = expand_points(parse_sweep_spec_text(body));
  ASSERT_EQ(a.size(), 50u);
  EXPECT_EQ(a, b);
  std::string other = body;
  other.replace(other.find("42"), 2, "43");
  EXPECT_NE(expand_points(parse_sweep_spec_text(other)), a);
  double mean = 0.0;
  for (const json& p : a) {
    const double payload = p[0].get<double>();
    EXPECT_GE(payload, 0.0);
    EXPECT_LT(payload, 2.0);
    ASSERT_TRUE(p[1].is_array());
    ASSERT_EQ(p[1].size(), 2u);
    mean += p[1][0].get<double>() / 50.0;
  }
  // The mean of 50 standard normals has sd 1/sqrt(50) = 0.14: 5 sd is 0.71.
  EXPECT_LT(std::abs(mean), 0.71);
}

TEST(SweepSpec, IntegerDrawsGiveEachSampleASeedOfItsOwnWithinTheRange) {
  const std::string body =
      R"({"mode": "random", "samples": 400, "seed": 5,
          "base": {"sensor": {"noise": {"q": [1e-5, 1e-5], "seed": 0}}},
          "draw": {"/sensor/noise/seed": {"integers": [3, 12]}}})";
  const SweepSpec spec = parse_sweep_spec_text(body);
  const std::vector<json> points = expand_points(spec);
  ASSERT_EQ(points.size(), 400u);
  std::array<int, 10> seen{};
  for (const json& p : points) {
    ASSERT_TRUE(p[0].is_number_integer()) << p.dump() << ": a seed must be an integer";
    const std::int64_t seed = p[0].get<std::int64_t>();
    ASSERT_GE(seed, 3);
    ASSERT_LE(seed, 12);
    ++seen[static_cast<std::size_t>(seed - 3)];
  }
  // Uniform on ten values: 40 each expected, sd 6; every value between 15 and 65 (4 sd).
  for (const int n : seen) {
    EXPECT_GT(n, 15);
    EXPECT_LT(n, 65);
  }
  // Each point is a valid job with that seed.
  EXPECT_EQ(point_job(spec, points[0]).scenario.sensor.noise.seed,
            static_cast<std::uint64_t>(points[0][0].get<std::int64_t>()));
  EXPECT_EQ(rejection(R"({"mode": "random", "samples": 2, "seed": 1,
                          "draw": {"/sensor/noise/seed": {"integers": [0.5, 3]}}})"),
            std::make_pair(422, std::string("/draw/~1sensor~1noise~1seed/integers")));
  EXPECT_EQ(rejection(R"({"mode": "random", "samples": 2, "seed": 1,
                          "draw": {"/sensor/noise/seed": {"integers": [9, 3]}}})"),
            std::make_pair(422, std::string("/draw/~1sensor~1noise~1seed/integers")));
}

TEST(SweepSpec, AStoredSpecIsReadAsItWasAcceptedWithoutTheNewerRefusals) {
  // Overlapping pointers and a control character in the name are refused when POSTed; a sweep
  // an older version stored with them is still read (validate_points = false), not failed.
  const std::string body = R"({"name": "tab\there", "mode": "grid", "vary": {
      "/controller/tau0": [30, 40], "/controller": [{"type": "unit_vector"}]}})";
  EXPECT_EQ(rejection(body).first, 400) << "the name first";
  EXPECT_NO_THROW(parse_sweep_spec_text(body, false));
  EXPECT_FALSE(name_problem("tab\there", false));
  EXPECT_TRUE(name_problem("tab\there", true));
}

// The planner against a metric with a known threshold: below 37.5 it misses, from it on it meets.
TEST(SweepSpec, SearchBisectsToTheThresholdWithinTheTolerance) {
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "search", "param": "/controller/tau0", "range": [10, 200],
          "metric": "rms_ee_error", "target": 0.005, "tolerance": 0.01})");
  std::vector<SearchEvaluation> done;
  SearchStep step;
  for (int i = 0; i < 100; ++i) {
    step = plan_search(spec, done);
    if (step.kind != SearchStep::Kind::kEvaluate) break;
    done.push_back({step.value, step.value >= 37.5 ? 0.001 : 0.5});
  }
  ASSERT_EQ(step.kind, SearchStep::Kind::kFound);
  EXPECT_GE(step.value, 37.5);
  EXPECT_LE(step.value, 37.5 * 1.01);
  EXPECT_EQ(step.metric_value, 0.001);
  EXPECT_LE(static_cast<std::int64_t>(done.size()), spec.total_points());
  EXPECT_EQ(done[0].value, 200.0);
  EXPECT_EQ(done[1].value, 10.0);
}

TEST(SweepSpec, ChatteringMeasuresAreMetricsAndTheCutoffAParameter) {
  for (const char* metric :
       {"rms_torque_rate", "chattering_power", "chattering_frequency", "switching_rate"}) {
    EXPECT_TRUE(is_metric(metric)) << metric;
    const SweepSpec spec = parse_sweep_spec_text(
        std::string(R"({"mode": "search", "param": "/controller/boundary_layer", "range": [0.01, 1],
                        "metric": ")") +
        metric + R"(", "target": 0.1})");
    EXPECT_EQ(spec.metric, metric);
  }
  EXPECT_NO_THROW(parse_sweep_spec_text(
      R"({"mode": "grid", "vary": {"/simulation/chattering_cutoff": [5, 20, 100]}})"));
  // A point with an impossible cutoff fails the request like any other.
  EXPECT_EQ(rejection(R"({"mode": "grid", "vary": {"/simulation/chattering_cutoff": [10, 0]}})"),
            std::make_pair(422, std::string("/vary/~1simulation~1chattering_cutoff")));
}

// Each of `parts` is in the message of a search that failed.
void expect_says(const SearchStep& step, std::initializer_list<std::string> parts) {
  ASSERT_EQ(step.kind, SearchStep::Kind::kOutOfRange);
  for (const std::string& part : parts) {
    EXPECT_NE(step.message.find(part), std::string::npos) << part << "\nnot in: " << step.message;
  }
}

// What the message says of an evaluation of /controller/tau0.
std::string end_of(const std::string& value, const std::string& metric, bool meets) {
  return "/controller/tau0 = " + value + " gives rms_ee_error = " + metric +
         (meets ? " (meets the target)" : " (does not meet it)");
}

const std::string kGrid = "mode \"grid\"";

TEST(SweepSpec, SearchEvaluatesBothEndsBeforeRefusingARangeThatDoesNotBracketTheTarget) {
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "search", "param": "/controller/tau0", "range": [10, 200],
          "metric": "rms_ee_error", "target": 0.005})");
  // hi misses: lo is evaluated too before the search gives up, so both ends can be reported.
  std::vector<SearchEvaluation> high_misses = {{200.0, 0.5}};
  SearchStep step = plan_search(spec, high_misses);
  EXPECT_EQ(step.kind, SearchStep::Kind::kEvaluate);
  EXPECT_EQ(step.value, 10.0);
  std::vector<SearchEvaluation> low_meets = {{200.0, 0.001}, {10.0, 0.001}};
  expect_says(plan_search(spec, low_meets),
              {"both ends of the range meet the target", end_of("10", "0.001", true),
               end_of("200", "0.001", true), "Lower lo"});
  // A failed point (no metric) does not meet the target, and is said to have failed.
  std::vector<SearchEvaluation> high_failed = {{200.0, std::nullopt}, {10.0, 0.7}, {44.7, 0.6}};
  expect_says(plan_search(spec, high_failed),
              {end_of("200", "nothing (the point failed)", false), end_of("10", "0.7", false)});
}

TEST(SweepSpec, AFailedSearchAboveTheTargetAtBothEndsSaysWhatEachShowed) {
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "search", "param": "/controller/tau0", "range": [10, 200],
          "metric": "rms_ee_error", "target": 0.005})");
  // Neither end meets it: the middle of the range (geometric, sqrt(10 · 200)) is tried first.
  std::vector<SearchEvaluation> ends = {{200.0, 0.02}, {10.0, 0.6}};
  const SearchStep probe = plan_search(spec, ends);
  ASSERT_EQ(probe.kind, SearchStep::Kind::kEvaluate);
  EXPECT_DOUBLE_EQ(probe.value, std::sqrt(2000.0));
  // Falling across the range, the middle in between: a larger hi may meet the target.
  std::vector<SearchEvaluation> falling = {{200.0, 0.02}, {10.0, 0.6}, {probe.value, 0.1}};
  const SearchStep step = plan_search(spec, falling);
  expect_says(step, {"neither end of the range meets the target rms_ee_error <= 0.005",
                     end_of("10", "0.6", false), end_of("200", "0.02", false),
                     "in the middle " + end_of("44.7214", "0.1", false), "raise hi", kGrid});
  // Rising across it: a larger hi will not help.
  std::vector<SearchEvaluation> rising = {{200.0, 0.6}, {10.0, 0.02}, {probe.value, 0.1}};
  const SearchStep up = plan_search(spec, rising);
  expect_says(up, {end_of("10", "0.02", false), end_of("200", "0.6", false), kGrid});
  EXPECT_EQ(up.message.find("raise hi"), std::string::npos) << up.message;
}

TEST(SweepSpec, AFailedSearchThatDipsInsideTheRangeSaysItIsNotMonotoneAndToLowerHi) {
  // The paper's error against tau0: too little tau0 does not track, too much chatters, and a
  // 5 mm target is met in between only (README: a search on [5, 500]). Lower at hi than at lo,
  // "raise hi" would be wrong; the middle shows the dip.
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "search", "param": "/controller/tau0", "range": [5, 500],
          "metric": "rms_ee_error", "target": 0.005})");
  for (const double middle : {0.0012, 0.008}) {  // meets the target, or only dips toward it
    std::vector<SearchEvaluation> valley = {{500.0, 0.0138}, {5.0, 1.5}, {50.0, middle}};
    const SearchStep step = plan_search(spec, valley);
    expect_says(step, {end_of("5", "1.5", false), end_of("500", "0.0138", false), "not monotone",
                       "Lower hi (to 50", kGrid});
    EXPECT_EQ(step.message.find("aise hi"), std::string::npos) << step.message;
  }
}

TEST(SweepSpec, AFailedSearchWhoseMetricIsNotMonotoneSuggestsTheGrid) {
  // The lower end meets the target and the upper does not: the metric rises somewhere in the
  // range, so no bisection applies. Both ends are reported; the advice is the grid, never
  // "raise hi".
  const SweepSpec spec = parse_sweep_spec_text(
      R"({"mode": "search", "param": "/controller/tau0", "range": [10, 200],
          "metric": "rms_ee_error", "target": 0.005})");
  std::vector<SearchEvaluation> rising = {{200.0, 0.009}, {10.0, 0.004}};
  const SearchStep step = plan_search(spec, rising);
  expect_says(step,
              {end_of("10", "0.004", true), end_of("200", "0.009", false), "not monotone", kGrid});
  EXPECT_EQ(step.message.find("aise hi"), std::string::npos) << step.message;
}

TEST(SweepSpec, PointJobSetsTheValueAndKeepsDefaultsThatDependOnIt) {
  const SweepSpec spec =
      parse_sweep_spec_text(R"({"mode": "grid", "vary": {"/trajectory/period": [5, 10]}})");
  const JobSpec job = point_job(spec, json::array({10}));
  const json resolved = to_json(job);
  EXPECT_EQ(resolved["trajectory"]["period"], 10.0);
  // The base left the duration to its default, the trajectory's motion time: it follows.
  EXPECT_EQ(resolved["simulation"]["duration"], 10.0);
}

}  // namespace
}  // namespace smcsim::server
