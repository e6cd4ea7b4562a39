#include "jobs/job_spec.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <set>

#include "api/problem.hpp"
#include "jobs/units.hpp"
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

// --- actuator and sensor sections ---------------------------------------------------------------

// The pointer of the InputError that resolve() throws for `body` (which must parse).
std::string range_error_path(const std::string& body) {
  JobSpec spec = parse_job_spec_text(body);
  try {
    resolve(spec);
  } catch (const InputError& e) {
    return e.path();
  }
  ADD_FAILURE() << "resolved: " << body;
  return "";
}

void expect_resolves(const std::string& body) {
  JobSpec spec = parse_job_spec_text(body);
  EXPECT_NO_THROW(resolve(spec)) << body;
}

constexpr const char* kFullLoop = R"({
    "actuator": {"time_constant": [0.004, 0.002], "delay_periods": 3, "rate_limit": [5000, 2500]},
    "sensor": {"resolution": [9.587379924285257e-05, 0.0001], "velocity": "difference",
               "velocity_cutoff": 120.5,
               "noise": {"q": [1e-05, 2e-05], "dq": [0, 0], "seed": 9007199254740992}}})";

TEST(JobSpec, ActuatorAndSensorRoundTripThroughTheResolvedSpec) {
  JobSpec spec = parse_job_spec_text(kFullLoop);
  resolve(spec);
  const json resolved = to_json(spec);
  JobSpec again = parse_job_spec(json::parse(resolved.dump()));
  resolve(again);
  EXPECT_EQ(to_json(again).dump(), resolved.dump());
  for (const Scenario* s : {&spec.scenario, &again.scenario}) {
    const Actuator& a = s->actuator;
    EXPECT_EQ(a.time_constant, Eigen::Vector2d(0.004, 0.002));
    EXPECT_EQ(a.delay_periods, 3);
    ASSERT_TRUE(a.rate_limit);
    EXPECT_EQ(*a.rate_limit, Eigen::Vector2d(5000, 2500));
    const Sensor& se = s->sensor;
    EXPECT_EQ(se.resolution, Eigen::Vector2d(9.587379924285257e-05, 0.0001));
    EXPECT_EQ(se.velocity, VelocityEstimate::kDifference);
    EXPECT_EQ(se.velocity_cutoff, 120.5);
    EXPECT_EQ(se.noise.q, Eigen::Vector2d(1e-05, 2e-05));
    EXPECT_EQ(se.noise.dq, Eigen::Vector2d(0, 0));
    EXPECT_EQ(se.noise.seed, kMaxNoiseSeed);  // 2^53 exactly, the largest accepted
    EXPECT_FALSE(s->ideal_loop());
  }
  EXPECT_EQ(resolved["sensor"]["noise"]["seed"].get<std::uint64_t>(), kMaxNoiseSeed);
  EXPECT_TRUE(resolved["sensor"]["noise"]["seed"].is_number_integer());
}

TEST(JobSpec, TheResolvedSpecOfAnIdealLoopHasNoActuatorOrSensorSection) {
  // As before the sections existed: older nodes read it, and an older POST retried with its
  // Idempotency-Key matches the stored spec.
  JobSpec spec = parse_job_spec_text("{}");
  resolve(spec);
  const json stored = to_json(spec);
  EXPECT_FALSE(stored.contains("actuator"));
  EXPECT_FALSE(stored.contains("sensor"));
  // One non-ideal field writes its section whole, and only that one.
  JobSpec lagged = parse_job_spec_text(R"({"actuator": {"delay_periods": 2}})");
  resolve(lagged);
  const json with_actuator = to_json(lagged);
  EXPECT_EQ(with_actuator["actuator"], json::parse(R"({"time_constant": [0, 0],
                                                       "delay_periods": 2, "rate_limit": null})"));
  EXPECT_FALSE(with_actuator.contains("sensor"));
  EXPECT_EQ(with_every_section(stored), to_json(spec, IdealSections::kWritten));
}

TEST(JobSpec, TheResolvedSpecWritesOutTheIdealActuatorAndSensorWithEveryDefault) {
  JobSpec spec = parse_job_spec_text("{}");
  EXPECT_TRUE(spec.scenario.ideal_loop());
  resolve(spec);
  const json resolved = to_json(spec, IdealSections::kWritten);
  EXPECT_EQ(resolved["actuator"], json::parse(R"({"time_constant": [0, 0], "delay_periods": 0,
                                                  "rate_limit": null})"));
  EXPECT_EQ(resolved["sensor"], json::parse(R"({"resolution": [0, 0], "velocity": "exact",
      "velocity_cutoff": null, "noise": {"q": [0, 0], "dq": [0, 0], "seed": null}})"));
  // So a sweep can vary a component of either on any base, and gets what it set.
  json varied = resolved;
  varied[json::json_pointer("/actuator/time_constant/0")] = 0.02;
  varied[json::json_pointer("/sensor/noise/q/1")] = 1e-4;
  varied[json::json_pointer("/sensor/noise/seed")] = 7;
  const JobSpec point = parse_job_spec(varied);
  EXPECT_EQ(point.scenario.actuator.time_constant, Eigen::Vector2d(0.02, 0.0));
  EXPECT_EQ(point.scenario.sensor.noise.q, Eigen::Vector2d(0.0, 1e-4));
  EXPECT_EQ(point.scenario.sensor.noise.seed, 7u);
}

TEST(JobSpec, ActuatorAndSensorShapeErrorsAreListedWithTheirPointers) {
  const auto errors = shape_errors(R"({
    "actuator": {"time_constant": [0.01], "delay_periods": 1.5, "rate_limit": 100, "lag": 1},
    "sensor": {"resolution": "fine", "velocity": 1, "velocity_cutoff": "10",
               "noise": {"q": [0, 0, 0], "dq": [0, "x"], "sead": 1}}})");
  EXPECT_EQ(paths(errors),
            (std::set<std::string>{"/actuator/time_constant", "/actuator/delay_periods",
                                   "/actuator/rate_limit", "/actuator/lag", "/sensor/resolution",
                                   "/sensor/velocity", "/sensor/velocity_cutoff",
                                   "/sensor/noise/q", "/sensor/noise/dq/1",
                                   "/sensor/noise/sead"}));
  EXPECT_EQ(paths(shape_errors(R"({"actuator": [], "sensor": null})")),
            (std::set<std::string>{"/actuator", "/sensor"}));
  EXPECT_EQ(paths(shape_errors(R"({"sensor": {"noise": 0.1}})")),
            std::set<std::string>{"/sensor/noise"});
}

TEST(JobSpec, ATimeConstantIsAPairOfNumbers) {
  for (const char* body : {R"({"actuator": {"time_constant": 0.01}})",
                           R"({"actuator": {"time_constant": [0.01, 0.01, 0.01]}})",
                           R"({"actuator": {"time_constant": null}})"}) {
    EXPECT_EQ(paths(shape_errors(body)), std::set<std::string>{"/actuator/time_constant"})
        << body;
  }
}

TEST(JobSpec, ATypoInTheActuatorIsAnUnknownField) {
  const auto errors = shape_errors(R"({"actuator": {"lag": [0.01, 0.01]}})");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/actuator/lag");
  EXPECT_NE(errors[0].message.find("time_constant"), std::string::npos) << "lists the allowed";
}

TEST(JobSpec, AnUnknownVelocityEstimateIs400) {
  const auto errors = shape_errors(R"({"sensor": {"velocity": "fast"}})");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/sensor/velocity");
  EXPECT_NE(errors[0].message.find("exact, difference"), std::string::npos) << errors[0].message;
  EXPECT_EQ(parse_job_spec_text(R"({"sensor": {"velocity": "exact"}})").scenario.sensor.velocity,
            VelocityEstimate::kExact);
}

TEST(JobSpec, ANoiseSeedMustBeANonNegativeIntegerOrNull) {
  for (const char* seed : {"1.5", "-1", "\"x\"", "true", "[1]", "-0.5"}) {
    EXPECT_EQ(paths(shape_errors(std::string(R"({"sensor": {"noise": {"seed": )") + seed + "}}}")),
              std::set<std::string>{"/sensor/noise/seed"})
        << seed;
  }
  const auto seed_of = [](const std::string& seed) {
    return parse_job_spec_text(R"({"sensor": {"noise": {"seed": )" + seed + "}}}")
        .scenario.sensor.noise.seed;
  };
  EXPECT_EQ(seed_of("0"), 0u);
  EXPECT_EQ(seed_of("4.0"), 4u);  // an integer, as JSON Schema counts them
  EXPECT_EQ(seed_of("-0"), 0u);
  EXPECT_EQ(seed_of("18446744073709551615"), std::numeric_limits<std::uint64_t>::max());
  EXPECT_FALSE(seed_of("null"));
  // Above 2^53 a seed is shape-valid and out of range: 422, from the core or, for one that
  // came as a double (beyond 2^64 it can only), from the parser.
  EXPECT_EQ(range_error_path(R"({"sensor": {"noise": {"seed": 9007199254740993}}})"),
            "/sensor/noise/seed");
  for (const char* body : {R"({"sensor": {"noise": {"seed": 1e17}}})",
                           R"({"sensor": {"noise": {"seed": 1e300}}})",
                           R"({"sensor": {"noise": {"seed": 100000000000000000000}}})"}) {
    try {
      parse_job_spec_text(body);
      ADD_FAILURE() << "accepted: " << body;
    } catch (const ApiError& e) {
      EXPECT_EQ(e.status(), 422) << body;
      EXPECT_EQ(paths(e.errors()), std::set<std::string>{"/sensor/noise/seed"}) << body;
    }
  }
}

TEST(JobSpec, ANegativeTimeConstantIs422) {
  EXPECT_EQ(range_error_path(R"({"actuator": {"time_constant": [-0.01, 0.01]}})"),
            "/actuator/time_constant/0");
  expect_resolves(R"({"actuator": {"time_constant": [0.01, 0]}})");
}

TEST(JobSpec, ADelayAbove1000ControlPeriodsIs422) {
  EXPECT_EQ(range_error_path(R"({"actuator": {"delay_periods": 1001}})"),
            "/actuator/delay_periods");
  EXPECT_EQ(range_error_path(R"({"actuator": {"delay_periods": -1}})"), "/actuator/delay_periods");
  expect_resolves(R"({"actuator": {"delay_periods": 1000}})");
  expect_resolves(R"({"actuator": {"delay_periods": 2.0}})");
  try {
    parse_job_spec_text(R"({"actuator": {"delay_periods": 1e12}})");
    ADD_FAILURE() << "accepted";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 422);
    EXPECT_EQ(paths(e.errors()), std::set<std::string>{"/actuator/delay_periods"});
  }
}

TEST(JobSpec, AnActuatorWithoutLagCannotHaveARateLimit) {
  EXPECT_EQ(range_error_path(R"({"actuator": {"rate_limit": [1000, 1000]}})"),
            "/actuator/rate_limit/0");
  EXPECT_EQ(range_error_path(
                R"({"actuator": {"time_constant": [0.01, 0], "rate_limit": [1000, 1000]}})"),
            "/actuator/rate_limit/1");
  EXPECT_EQ(range_error_path(
                R"({"actuator": {"time_constant": [0.01, 0.01], "rate_limit": [0, 1000]}})"),
            "/actuator/rate_limit/0");
  expect_resolves(R"({"actuator": {"time_constant": [0.01, 0.01], "rate_limit": [1000, 1000]}})");
  expect_resolves(R"({"actuator": {"rate_limit": null}})");
}

TEST(JobSpec, AVelocityCutoffAtTheNyquistFrequencyIs422) {
  // The default control period is 1 ms: Nyquist is 500 Hz.
  EXPECT_EQ(range_error_path(R"({"sensor": {"velocity_cutoff": 500}})"), "/sensor/velocity_cutoff");
  EXPECT_EQ(range_error_path(R"({"sensor": {"velocity_cutoff": 0}})"), "/sensor/velocity_cutoff");
  expect_resolves(R"({"sensor": {"velocity_cutoff": 499}})");
  expect_resolves(R"({"sensor": {"velocity_cutoff": 500},
                      "simulation": {"control_period": 0.0005}})");
  expect_resolves(R"({"sensor": {"velocity_cutoff": null}})");
}

TEST(JobSpec, NoiseWithoutASeedIs422) {
  EXPECT_EQ(range_error_path(R"({"sensor": {"noise": {"q": [1e-4, 0]}}})"), "/sensor/noise/seed");
  EXPECT_EQ(range_error_path(R"({"sensor": {"noise": {"dq": [0, 1e-3], "seed": null}}})"),
            "/sensor/noise/seed");
  expect_resolves(R"({"sensor": {"noise": {"q": [1e-4, 0], "seed": 3}}})");
  expect_resolves(R"({"sensor": {"noise": {"seed": 3}}})");  // a seed without noise is harmless
}

TEST(JobSpec, VelocityNoiseWithTheDifferenceEstimateIs422) {
  EXPECT_EQ(range_error_path(R"({"sensor": {"velocity": "difference",
                                            "noise": {"dq": [0.01, 0], "seed": 1}}})"),
            "/sensor/noise/dq");
  expect_resolves(R"({"sensor": {"velocity": "difference", "noise": {"q": [1e-4, 1e-4], "seed": 1}}})");
}

TEST(JobSpec, ANegativeResolutionOrNoiseIs422) {
  // NaN cannot be written in JSON; a negative number is the out-of-range value a body can send.
  EXPECT_EQ(range_error_path(R"({"sensor": {"resolution": [0, -1]}})"), "/sensor/resolution/1");
  EXPECT_EQ(range_error_path(R"({"sensor": {"noise": {"q": [-1, 0], "seed": 1}}})"),
            "/sensor/noise/q/0");
  EXPECT_EQ(range_error_path(R"({"sensor": {"noise": {"dq": [0, -1], "seed": 1}}})"),
            "/sensor/noise/dq/1");
}

TEST(JobSpec, MetricsJsonHasTheCommandsChatteringMeasures) {
  smcsim::Metrics m;
  m.torque_variation_cmd = 1.0;
  m.rms_torque_rate_cmd = 2.0;
  m.chattering_power_cmd = 0.5;
  json j = to_json(m);
  EXPECT_EQ(j["torque_variation_cmd"], 1.0);
  EXPECT_EQ(j["rms_torque_rate_cmd"], 2.0);
  EXPECT_EQ(j["chattering_power_cmd"], 0.5);
  ASSERT_TRUE(j.contains("chattering_frequency_cmd"));
  EXPECT_TRUE(j["chattering_frequency_cmd"].is_null());
  m.chattering_frequency_cmd = 37.5;
  EXPECT_EQ(to_json(m)["chattering_frequency_cmd"], 37.5);
  EXPECT_EQ(units_json()["torque_variation_cmd"], "N·m/s");
  EXPECT_EQ(units_json()["rms_torque_rate_cmd"], "N·m/s");
  EXPECT_EQ(units_json()["chattering_power_cmd"], "1");
  EXPECT_EQ(units_json()["chattering_frequency_cmd"], "Hz");
}

TEST(JobSpec, ChatteringPredictionJsonHasEachJointOrNullAndANullReasonWhenThereIsNone) {
  ChatteringPrediction p;
  p.joints[1] = JointChattering{31.5, 40.0, 0.25};
  p.reason = "joint 1 has a boundary layer: not a relay";
  EXPECT_EQ(to_json(p), json::parse(R"({"joints": [null, {"frequency": 31.5,
      "torque_amplitude": 40.0, "s_amplitude": 0.25}], "reason": "joint 1 has a boundary layer: not a relay"})"));
  EXPECT_EQ(to_json(ChatteringPrediction{}),
            json::parse(R"({"joints": [null, null], "reason": null})"));
  // And of a real scenario: the componentwise relay behind a lag.
  JobSpec spec = parse_job_spec_text(R"({"controller": {"type": "componentwise"},
      "actuator": {"time_constant": [0.005, 0.005]}})");
  resolve(spec);
  const json predicted = to_json(predict_chattering(spec.scenario));
  ASSERT_EQ(predicted["joints"].size(), 2u);
  for (const json& joint : predicted["joints"]) {
    ASSERT_TRUE(joint.is_object()) << predicted.dump();
    EXPECT_GT(joint["frequency"].get<double>(), 0.0);
    EXPECT_GT(joint["torque_amplitude"].get<double>(), 0.0);
    EXPECT_GT(joint["s_amplitude"].get<double>(), 0.0);
  }
  EXPECT_TRUE(predicted["reason"].is_null()) << predicted.dump();
}

TEST(JobSpec, BoundsRequestTakesAnActuatorAndValidatesIt) {
  const BoundsRequest ideal = parse_bounds_request(json::parse("{}"));
  EXPECT_TRUE(ideal.actuator.ideal());
  EXPECT_FALSE(bounds_assumption(ideal.actuator));
  const BoundsRequest lagged = parse_bounds_request(
      json::parse(R"({"actuator": {"time_constant": [0.01, 0.01], "delay_periods": 2}})"));
  EXPECT_EQ(lagged.actuator.time_constant, Eigen::Vector2d(0.01, 0.01));
  EXPECT_EQ(lagged.actuator.delay_periods, 2);
  EXPECT_EQ(bounds_assumption(lagged.actuator),
            "tau0_min is the sufficient condition for an ideal actuator (the torque reaches the "
            "arm at once); with a lag of T = 0.01 s and a delay of 2 control periods it is not "
            "a guarantee: the loop can chatter or lose the manifold");
  try {
    parse_bounds_request(json::parse(R"({"actuator": {"lag": 1, "delay_periods": "2"}})"));
    ADD_FAILURE() << "accepted";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 400);
    EXPECT_EQ(paths(e.errors()),
              (std::set<std::string>{"/actuator/lag", "/actuator/delay_periods"}));
  }
  try {
    parse_bounds_request(json::parse(R"({"actuator": {"time_constant": [-1, 0]}})"));
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {  // 422 at the router, as resolve()'s
    EXPECT_EQ(e.path(), "/actuator/time_constant/0");
  }
}

TEST(JobSpec, BoundsAssumptionNamesEachNonIdealPartOfTheActuator) {
  Actuator a;
  a.delay_periods = 1;
  EXPECT_NE(bounds_assumption(a)->find("with a delay of 1 control period it is not"),
            std::string::npos)
      << *bounds_assumption(a);
  a.time_constant = {0.02, 0.0};
  a.rate_limit = Eigen::Vector2d(800.0, 800.0);
  EXPECT_NE(bounds_assumption(a)->find("with a lag of T = (0.02, 0) s, a delay of 1 control "
                                       "period and a rate limit of 800 N·m/s it is not"),
            std::string::npos)
      << *bounds_assumption(a);
}

TEST(Units, EveryNumberOfTheResolvedSpecHasANameAndAUnitForSweepAxes) {
  JobSpec spec = parse_job_spec_text(kFullLoop);
  resolve(spec);
  const json flat = to_json(spec).flatten();
  for (const auto& [pointer, value] : flat.items()) {
    if (pointer == "/name" || (!value.is_number() && !value.is_null())) continue;  // choices
    EXPECT_NE(units::find_field(pointer).field, nullptr) << pointer;
  }
  EXPECT_EQ(units::field_label("/actuator/time_constant/0"), "actuator lag T, joint 1 (s)");
  EXPECT_EQ(units::field_label("/actuator/delay_periods"), "delay (control periods)");
  EXPECT_EQ(units::field_label("/actuator/rate_limit/1"), "torque rate limit, joint 2 (N·m/s)");
  EXPECT_EQ(units::field_label("/sensor/resolution/0"), "encoder resolution, joint 1 (rad)");
  EXPECT_EQ(units::field_label("/sensor/velocity_cutoff"), "velocity cutoff (Hz)");
  EXPECT_EQ(units::field_label("/sensor/noise/q/0"), "angle noise σ, joint 1 (rad)");
  EXPECT_EQ(units::field_label("/sensor/noise/dq/1"), "velocity noise σ, joint 2 (rad/s)");
  EXPECT_EQ(units::field_label("/sensor/noise/seed"), "noise seed");
  EXPECT_EQ(units::field_unit("/sensor/noise/dq/0"), "rad/s");
  EXPECT_EQ(units::metric_column("chattering_frequency_cmd"), "chattering_frequency_cmd_Hz");
  EXPECT_EQ(units::metric_column("chattering_power_cmd"), "chattering_power_cmd");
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
