#include "jobs/job_spec.hpp"

#include <gtest/gtest.h>

#include <set>

#include "api/problem.hpp"
#include "smcsim/errors.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

std::vector<FieldError> shape_errors(const std::string& body) {
  try {
    parse_job_spec_text(body);
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 400) << e.what();
    return e.errors();
  }
  ADD_FAILURE() << "accepted: " << body;
  return {};
}

std::set<std::string> paths(const std::vector<FieldError>& errors) {
  std::set<std::string> out;
  for (const FieldError& e : errors) out.insert(e.path);
  return out;
}

TEST(JobSpec, EmptyBodyIsThePaperScenario) {
  const JobSpec spec = parse_job_spec_text("{}");
  const Scenario paper;
  const Scenario& s = spec.scenario;
  EXPECT_FALSE(spec.name);
  EXPECT_EQ(s.robot.m1, 10.0);
  EXPECT_EQ(s.robot.m2, 1.0);
  ASSERT_TRUE(std::holds_alternative<Circle>(s.trajectory));
  EXPECT_EQ(std::get<Circle>(s.trajectory).radius, 0.5);
  ASSERT_TRUE(std::holds_alternative<UnitVector>(s.controller));
  EXPECT_EQ(std::get<UnitVector>(s.controller).tau0, 50.0);
  EXPECT_EQ(s.simulation.duration, paper.simulation.duration);
  EXPECT_EQ(s.simulation.control_period, 1e-3);
  EXPECT_EQ(s.simulation.substeps, 4);
  EXPECT_FALSE(s.torque_limit);
}

TEST(JobSpec, DurationDefaultsToTheTrajectoryMotionTime) {
  const JobSpec spec = parse_job_spec_text(R"({"trajectory": {"type": "line", "duration": 2}})");
  EXPECT_EQ(spec.scenario.simulation.duration, 2.0);
}

TEST(JobSpec, ATypoIsAnUnknownFieldNotASilentDefault) {
  const auto errors = shape_errors(R"({"controller": {"type": "unit_vector", "tau_0": 20}})");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/controller/tau_0");
  EXPECT_NE(errors[0].message.find("tau0"), std::string::npos) << "lists the allowed names";
}

TEST(JobSpec, EveryShapeErrorIsListedWithItsPointer) {
  const auto errors = shape_errors(R"({
    "nme": 1, "robot": {"m1": "10", "friction": [0]},
    "trajectory": {"type": "spiral"},
    "controller": {"type": "componentwise", "tau0": 5},
    "torque_limit": [1, "x"], "disturbance": [],
    "simulation": {"substeps": 2.5, "record_every": true, "initial_state": {"q": [0, 0, 0]}},
    "a/b~c": 0})");
  EXPECT_EQ(paths(errors),
            (std::set<std::string>{"/nme", "/robot/m1", "/robot/friction", "/trajectory/type",
                                   "/controller/tau0", "/torque_limit/1", "/disturbance",
                                   "/simulation/substeps", "/simulation/record_every",
                                   "/simulation/initial_state/q", "/a~1b~0c"}));
}

TEST(JobSpec, FieldsOfTheOtherTrajectoryOrControllerTypeAreUnknown) {
  EXPECT_EQ(paths(shape_errors(R"({"trajectory": {"type": "circle", "start": [1, 1]}})")),
            std::set<std::string>{"/trajectory/start"});
  EXPECT_EQ(paths(shape_errors(R"({"controller": {"type": "computed_torque", "tau0": 1}})")),
            std::set<std::string>{"/controller/tau0"});
}

TEST(JobSpec, MalformedJsonNanInfinityAndOverflowAre400) {
  for (const char* body : {"{", "{\"robot\": {\"m1\": NaN}}", "{\"robot\": {\"m1\": Infinity}}",
                           "{\"robot\": {\"m1\": 1e400}}", "[1, 2]", "null", "\"x\""}) {
    try {
      parse_job_spec_text(body);
      ADD_FAILURE() << "accepted " << body;
    } catch (const ApiError& e) {
      EXPECT_EQ(e.status(), 400) << body;
    }
  }
}

TEST(JobSpec, IntegralFloatsAreIntegersAndHugeIntegersAreRangeErrors) {
  EXPECT_EQ(
      parse_job_spec_text(R"({"simulation": {"substeps": 8.0}})").scenario.simulation.substeps, 8);
  try {
    parse_job_spec_text(R"({"simulation": {"substeps": 1e12}})");
    ADD_FAILURE() << "accepted";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 422);
    ASSERT_EQ(e.errors().size(), 1u);
    EXPECT_EQ(e.errors()[0].path, "/simulation/substeps");
  }
}

TEST(JobSpec, NamesLongerThan200CodePointsAreRejected) {
  std::string ok(200, 'a');
  EXPECT_EQ(parse_job_spec_text(json{{"name", ok}}.dump()).name, ok);
  std::string accented;
  for (int i = 0; i < 200; ++i) accented += "\xC3\xA9";  // 200 × 'é', 400 bytes
  EXPECT_TRUE(parse_job_spec_text(json{{"name", accented}}.dump()).name);
  EXPECT_EQ(paths(shape_errors(json{{"name", ok + "a"}}.dump())), std::set<std::string>{"/name"});
}

TEST(JobSpec, ResolveRejectsImpossibleValuesWithTheirPath) {
  JobSpec spec = parse_job_spec_text(R"({"trajectory": {"center": [3, 3]}})");
  try {
    resolve(spec);
    FAIL() << "accepted an unreachable circle";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/trajectory");
  }
}

TEST(JobSpec, ResolvedSpecRoundTripsAndFillsTheInitialState) {
  JobSpec spec = parse_job_spec_text(R"({"name": "x", "controller": {"type": "super_twisting",
      "k1": [20, 8]}, "torque_limit": [80, 40], "plant": {"payload": 0.5},
      "simulation": {"record_every": 10}})");
  resolve(spec);
  const json resolved = to_json(spec);
  ASSERT_TRUE(resolved["simulation"]["initial_state"].contains("q"));
  ASSERT_TRUE(resolved["simulation"]["initial_state"].contains("dq"));
  JobSpec again = parse_job_spec(json::parse(resolved.dump()));
  resolve(again);
  EXPECT_EQ(to_json(again).dump(), resolved.dump());  // doubles round-trip exactly
  const Eigen::Vector2d q0 = *again.scenario.simulation.q0;
  const DesiredState d0 = desired_state(again.scenario.robot, again.scenario.trajectory, 0.0);
  EXPECT_EQ(q0, d0.q);
}

TEST(JobSpec, ChatteringCutoffDefaultsTo10HzAndIsWrittenOut) {
  JobSpec spec = parse_job_spec_text("{}");
  EXPECT_EQ(spec.scenario.simulation.chattering_cutoff, 10.0);
  resolve(spec);
  EXPECT_EQ(to_json(spec)["simulation"]["chattering_cutoff"], 10.0);
  JobSpec set = parse_job_spec_text(R"({"simulation": {"chattering_cutoff": 25.5}})");
  resolve(set);
  EXPECT_EQ(to_json(set)["simulation"]["chattering_cutoff"], 25.5);
}

TEST(JobSpec, ChatteringCutoffOfTheWrongTypeIs400) {
  for (const char* body : {R"({"simulation": {"chattering_cutoff": "10"}})",
                           R"({"simulation": {"chattering_cutoff": null}})",
                           R"({"simulation": {"chattering_cutoff": [10]}})"}) {
    EXPECT_EQ(paths(shape_errors(body)), std::set<std::string>{"/simulation/chattering_cutoff"})
        << body;
  }
}

TEST(JobSpec, ChatteringCutoffOutOfRangeIs422WithItsPointer) {
  for (const char* body : {R"({"simulation": {"chattering_cutoff": 0}})",
                           R"({"simulation": {"chattering_cutoff": -3}})"}) {
    JobSpec spec = parse_job_spec_text(body);
    try {
      resolve(spec);
      ADD_FAILURE() << "accepted: " << body;
    } catch (const InputError& e) {
      EXPECT_EQ(e.path(), "/simulation/chattering_cutoff") << body;
    }
  }
  // At or above the Nyquist frequency of the record (50 Hz here) it is valid and measures
  // nothing: the default 10 Hz must not reject a coarse recording that was always accepted.
  for (const char* body : {R"({"simulation": {"record_every": 10, "chattering_cutoff": 50}})",
                           R"({"simulation": {"record_every": 1000}})"}) {
    JobSpec spec = parse_job_spec_text(body);
    EXPECT_NO_THROW(resolve(spec)) << body;
  }
}

TEST(JobSpec, MetricsJsonHasTheChatteringMeasuresWithANullFrequencyWhenNone) {
  smcsim::Metrics m;
  m.rms_torque_rate = 1.5;
  m.chattering_power = 0.25;
  m.switching_rate = 12.0;
  json j = to_json(m);
  EXPECT_EQ(j["rms_torque_rate"], 1.5);
  EXPECT_EQ(j["chattering_power"], 0.25);
  EXPECT_EQ(j["switching_rate"], 12.0);
  EXPECT_TRUE(j.contains("chattering_frequency"));
  EXPECT_TRUE(j["chattering_frequency"].is_null());
  m.chattering_frequency = 480.0;
  EXPECT_EQ(to_json(m)["chattering_frequency"], 480.0);
}

TEST(JobSpec, UnitsNameEveryKeyOfMetricsAndBoundsAndNothingElse) {
  // A metric added without a unit (jobs/units.hpp) fails here, not silently in the API.
  std::set<std::string> keys;
  for (const json& part : {to_json(smcsim::Metrics{}), to_json(Bounds{})}) {
    for (const auto& [key, value] : part.items()) keys.insert(key);
  }
  std::set<std::string> with_units;
  for (const auto& [key, unit] : units_json().items()) {
    with_units.insert(key);
    EXPECT_FALSE(unit.get<std::string>().empty()) << key;
  }
  EXPECT_EQ(with_units, keys);
  EXPECT_EQ(units_json()["control_energy"], "N²·m²·s");
  EXPECT_EQ(units_json()["a_plus"], "rad/s²");
}

TEST(JobSpec, BoundsRequestIsStrictToo) {
  EXPECT_EQ(parse_bounds_request(json::parse(R"({"xi": 2})")).xi, 2.0);
  try {
    parse_bounds_request(json::parse(R"({"controller": {}})"));
    FAIL() << "accepted";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 400);
    EXPECT_EQ(paths(e.errors()), std::set<std::string>{"/controller"});
  }
}

}  // namespace
}  // namespace smcsim::server
