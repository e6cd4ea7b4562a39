#include "smcsim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "smcsim/desired_path.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/integrator.hpp"
#include "instant.hpp"
#include "validation.hpp"
#include "smcsim/kinematics.hpp"
#include "smcsim/trig.hpp"

namespace smcsim {
namespace {

using State = Eigen::Matrix<double, 4, 1>;
// (q1, q2, dq1, dq2, cos q2, sin q2) inside a hold interval.
using PlantState = Eigen::Matrix<double, 6, 1>;

// The time derivative of the first six components of a hold's state (PlantState, or the
// lagged state that carries the applied torque after them) under the torque `applied`:
// (dq, ddq, d/dt cos q2, d/dt sin q2). One definition for hold() and lagged_hold().
template <class HoldState>
[[gnu::always_inline]] inline void plant_rates(const InertiaConstants<double>& inertia,
                                               const HoldState& s, const Eigen::Vector2d& applied,
                                               HoldState& dx) {
  dx[0] = s[2];
  dx[1] = s[3];
  joint_accelerations(inertia, s[4], s[5], s[2], s[3], applied[0], applied[1], dx[2], dx[3]);
  dx[4] = -s[5] * s[3];
  dx[5] = s[4] * s[3];
}

void require_finite(const Eigen::Vector2d& v, const std::string& path) {
  for (Eigen::Index i = 0; i < 2; ++i) {
    if (!std::isfinite(v[i])) throw InputError(path + "/" + std::to_string(i), "must be finite");
  }
}

}  // namespace

Eigen::Vector2d disturbance_torque(const Disturbance& disturbance, double t) {
  if (disturbance.frequency == 0.0) return disturbance.constant;
  return disturbance.constant +
         disturbance.amplitude * sin_cos(2.0 * std::numbers::pi * disturbance.frequency * t).sin;
}

std::int64_t Scenario::control_steps() const {
  return std::llround(simulation.duration / simulation.control_period);
}

std::int64_t Scenario::sample_count() const {
  const std::int64_t steps = control_steps();
  const std::int64_t every = simulation.record_every;
  return steps / every + 1 + (steps % every != 0 ? 1 : 0);
}

void Scenario::validate() const {
  robot.validate();
  if (!std::isfinite(payload) || payload < 0.0) {
    throw InputError("/plant/payload",
                     "must be a finite number >= 0, got " + format_number(payload));
  }
  smcsim::validate(trajectory);
  smcsim::validate(controller);
  if (torque_limit) {
    detail::require_each(*torque_limit, "/torque_limit", detail::Bound::kPositive);
  }
  require_finite(disturbance.constant, "/disturbance/constant");
  detail::require_each(disturbance.amplitude, "/disturbance/amplitude", detail::Bound::kNonNegative);
  if (!std::isfinite(disturbance.frequency) || disturbance.frequency < 0.0) {
    throw InputError("/disturbance/frequency",
                     "must be a finite number >= 0, got " + format_number(disturbance.frequency));
  }

  const SimulationOptions& o = simulation;
  if (!std::isfinite(o.duration) || o.duration <= 0.0) {
    throw InputError("/simulation/duration",
                     "must be a finite number > 0, got " + format_number(o.duration));
  }
  if (!std::isfinite(o.control_period) || o.control_period <= 0.0) {
    throw InputError("/simulation/control_period",
                     "must be a finite number > 0, got " + format_number(o.control_period));
  }
  if (o.substeps < 1 || o.substeps > 1000) {
    throw InputError("/simulation/substeps",
                     "must be an integer in [1, 1000], got " + std::to_string(o.substeps));
  }
  if (o.record_every < 1) {
    throw InputError("/simulation/record_every",
                     "must be an integer >= 1, got " + std::to_string(o.record_every));
  }
  if (!std::isfinite(o.reach_threshold) || o.reach_threshold <= 0.0) {
    throw InputError("/simulation/reach_threshold",
                     "must be a finite number > 0, got " + format_number(o.reach_threshold));
  }
  if (!std::isfinite(o.chattering_cutoff) || o.chattering_cutoff <= 0.0) {
    throw InputError("/simulation/chattering_cutoff",
                     "must be a finite number > 0, got " + format_number(o.chattering_cutoff));
  }
  const double ratio = o.duration / o.control_period;
  if (ratio > static_cast<double>(kMaxControlSteps)) {
    throw InputError("/simulation/duration", "duration / control_period = " + format_number(ratio) +
                                                 " control steps, above the limit of " +
                                                 std::to_string(kMaxControlSteps));
  }
  // A duration that is not a whole number of hold intervals would silently be rounded.
  if (std::abs(ratio - std::round(ratio)) > 1e-9 * std::max(1.0, ratio) || std::round(ratio) < 1) {
    throw InputError("/simulation/duration",
                     "must be a whole multiple of control_period: " + format_number(o.duration) +
                         " / " + format_number(o.control_period) + " = " + format_number(ratio));
  }
  if (sample_count() > kMaxSamples) {
    throw InputError("/simulation/record_every",
                     std::to_string(sample_count()) + " recorded samples, above the limit of " +
                         std::to_string(kMaxSamples) + ": raise record_every");
  }
  if (o.q0) require_finite(*o.q0, "/simulation/initial_state/q");
  if (o.dq0) require_finite(*o.dq0, "/simulation/initial_state/dq");
  actuator.validate();
  // RK4 on the lag dtau_a/dt = -tau_a / T is stable for h / T <= 2.785 only, and accurate (2 %
  // a step) for h <= T: a shorter lag is a drive faster than the integration can follow.
  const double h = o.control_period / o.substeps;
  for (Eigen::Index i = 0; i < 2; ++i) {
    const double t = actuator.time_constant[i];
    if (t > 0.0 && t < h) {
      throw InputError("/actuator/time_constant/" + std::to_string(i),
                       "a lag of " + format_number(t) + " s is shorter than the RK4 step " +
                           "control_period / substeps = " + format_number(h) +
                           " s: raise simulation.substeps to at least " +
                           std::to_string(static_cast<long long>(
                               std::ceil(o.control_period / t))) +
                           ", or set 0 (no lag)");
    }
  }
  // A command that never reaches the arm within the run is a mistake, not a scenario.
  if (actuator.delay_periods >= control_steps()) {
    throw InputError("/actuator/delay_periods",
                     std::to_string(actuator.delay_periods) + " control periods of delay is the "
                         "whole run (" + std::to_string(control_steps()) +
                         " periods): no command would reach the arm");
  }
  sensor.validate(o.control_period);
  check_reachable(robot, trajectory);
}

Simulation::Simulation(const Scenario& scenario, const DesiredPath* desired)
    : scenario_(scenario),
      desired_(desired),
      plant_(),
      steps_(0),
      disturbed_(false),
      measured_(false),
      lagged_(false),
      inverse_t_(Eigen::Vector2d::Zero()),
      alpha_(1.0),
      cursor_() {
  scenario.validate();
  if (desired != nullptr && !matches(*desired, scenario)) {
    throw std::invalid_argument(
        "simulate: the desired path was computed for another nominal robot, trajectory, "
        "control_period or duration than the scenario's");
  }
  plant_ = with_payload(scenario.robot, scenario.payload);
  steps_ = scenario.control_steps();
  disturbed_ = loop_shape(scenario).disturbed;
  cursor_.d = detail::first_desired(scenario, desired);
  const SimulationOptions& o = scenario.simulation;
  cursor_.x << o.q0.value_or(cursor_.d.q), o.dq0.value_or(cursor_.d.dq);
  cursor_.k = 0;
  measured_ = !scenario.ideal_loop();
  lagged_ = scenario.actuator.lagged();
  inverse_t_ = inverse_time_constants(scenario.actuator);
  alpha_ = filter_gain(scenario.sensor, o.control_period);
  delay_line_.assign(static_cast<std::size_t>(scenario.actuator.delay_periods),
                     Eigen::Vector2d::Zero());
  cursor_.tau_a = Eigen::Vector2d::Zero();  // tau_a(0) = 0 on a lagged joint
}

bool Simulation::advance(Trace& out, std::int64_t max_samples, const ProgressHook& hook) {
  return run(out, max_samples, hook);
}

bool Simulation::advance(std::vector<Sample>& out, std::int64_t max_samples,
                         const ProgressHook& hook) {
  return run(out, max_samples, hook);
}

template <class Out>
[[gnu::always_inline]] inline bool Simulation::instant(Cursor& c, Out& out,
                                                       const ProgressHook& hook,
                                                       Eigen::Vector2d& tau) {
  const Scenario& scenario = scenario_;
  const SimulationOptions& o = scenario.simulation;
  const std::int64_t k = c.k;
  const double t = detail::instant_time(k, o.control_period);
  const Eigen::Vector2d q = c.x.head<2>();
  const Eigen::Vector2d dq = c.x.tail<2>();
  if (!c.x.allFinite() || dq.cwiseAbs().maxCoeff() > kMaxJointSpeed) {
    outcome_ = Outcome::kDiverged;
    message_ = "the simulation diverged at t = " + format_number(t) + " s: joint speed beyond " +
               format_number(kMaxJointSpeed) +
               " rad/s or a non-finite state (gains too high for control_period?)";
    ended_ = true;
    return false;
  }
  if (k > 0) c.d = detail::next_desired(scenario, desired_, k, c.d);
  if (measured_) {
    measured_instant(c, out, t, tau);
  } else {
    const ControlOutput u =
        control(scenario.controller, scenario.robot, c.controller_state, q, dq, c.d,
                o.control_period);
    tau = apply_torque_limit(u.tau, scenario.torque_limit);
    if (k % o.record_every == 0 || k == steps_) {
      out.push_back(detail::make_sample(t, q, dq, c.d, u, tau, forward_kinematics(plant_, q)));
    }
  }
  if (k == steps_) {
    ended_ = true;
    return false;
  }
  const std::int64_t poll_every = std::max<std::int64_t>(1, kHookEveryRk4Steps / o.substeps);
  if (hook && k > 0 && k % poll_every == 0 &&
      !hook(static_cast<double>(k) / static_cast<double>(steps_))) {
    outcome_ = Outcome::kCanceled;
    message_ = "canceled at t = " + format_number(t) + " s";
    ended_ = true;
    return false;
  }
  return true;
}

template <class Out>
void Simulation::measured_instant(Cursor& c, Out& out, double t, Eigen::Vector2d& tau) {
  const Scenario& scenario = scenario_;
  const SimulationOptions& o = scenario.simulation;
  const std::int64_t k = c.k;
  const Eigen::Vector2d q = c.x.head<2>();
  const Eigen::Vector2d dq = c.x.tail<2>();
  const Measurement m =
      measure(scenario.sensor, alpha_, c.sensor, k, q, dq, o.control_period);
  const ControlOutput u = control(scenario.controller, scenario.robot, c.controller_state, m.q,
                                  m.dq, c.d, o.control_period);
  const Eigen::Vector2d command = apply_torque_limit(u.tau, scenario.torque_limit);
  // The command of instant k - d reaches the actuator now; nothing before the first arrives.
  Eigen::Vector2d at_actuator = command;
  if (!delay_line_.empty()) {
    const auto d = static_cast<std::int64_t>(delay_line_.size());
    Eigen::Vector2d& slot = delay_line_[static_cast<std::size_t>(k % d)];
    at_actuator = k >= d ? slot : Eigen::Vector2d::Zero();
    slot = command;
  }
  // A joint without lag receives the command at the actuator at once; a lagged one's torque is
  // its state, integrated by lagged_hold().
  for (Eigen::Index i = 0; i < 2; ++i) {
    if (inverse_t_[i] == 0.0) c.tau_a[i] = at_actuator[i];
  }
  if (k % o.record_every == 0 || k == steps_) {
    Sample sample =
        detail::make_sample(t, q, dq, c.d, u, c.tau_a, forward_kinematics(plant_, q));
    detail::add_measured(sample, command, m.q, m.dq);
    out.push_back(sample);
  }
  tau = at_actuator;
}

void Simulation::lagged_hold(Cursor& c, const Eigen::Vector2d& u) const {
  using LaggedState = Eigen::Matrix<double, 8, 1>;  // PlantState, then tau_a
  const Scenario& scenario = scenario_;
  const SimulationOptions& o = scenario.simulation;
  const double h = o.control_period / o.substeps;
  const double t = detail::instant_time(c.k, o.control_period);
  const bool disturbed = disturbed_;
  const InertiaConstants<double> inertia = inertia_constants(plant_);
  const Actuator& actuator = scenario.actuator;
  const Eigen::Vector2d inverse_t = inverse_t_;
  const auto rhs = [&](double time, const LaggedState& s) __attribute__((always_inline))
                       -> LaggedState {
    const Eigen::Vector2d tau_a = s.tail<2>();
    Eigen::Vector2d applied = tau_a;
    if (disturbed) applied += disturbance_torque(scenario.disturbance, time);
    LaggedState dx;
    plant_rates(inertia, s, applied, dx);
    dx.tail<2>() = actuator_rate(actuator, inverse_t, u, tau_a);
    return dx;
  };
  const SinCos elbow = sin_cos(c.x[1]);
  LaggedState p;
  p << c.x, elbow.cos, elbow.sin, c.tau_a;
  for (int i = 0; i < o.substeps; ++i) p = rk4_step(rhs, t + i * h, p, h);
  c.x = p.head<4>();
  c.tau_a = p.tail<2>();
  ++c.k;
}

[[gnu::always_inline]] inline void Simulation::hold(Cursor& c, const Eigen::Vector2d& tau) const {
  const Scenario& scenario = scenario_;
  const SimulationOptions& o = scenario.simulation;
  const double h = o.control_period / o.substeps;
  const double t = detail::instant_time(c.k, o.control_period);
  const bool disturbed = disturbed_;
  const InertiaConstants<double> inertia = inertia_constants(plant_);
  // The plant's state carries (cos q2, sin q2) beside q and dq and integrates it with them,
  // d/dt (cos q2, sin q2) = (-sin q2, cos q2) dq2, so no RK4 stage evaluates a sine: in the
  // step loop's dependency chain each stage used to wait for one (2.81 -> 2.30 ms on the
  // paper scenario). It is set from q2 at every control instant, so its round-off cannot
  // drift; against a loop with std::sin/cos in every stage, q differs by 2.2e-16 rad over
  // the paper scenario (Simulator.MatchesAStraightforwardReferenceLoopForASmoothLaw).
  // always_inline: GCC otherwise keeps the lambda out of line in rk4_step and every stage
  // returns its derivative through memory (3.07 -> 2.75 ms); rk4_step itself is always
  // inlined for the same reason (integrator.hpp).
  const auto rhs = [&](double time, const PlantState& s) __attribute__((always_inline))
                       -> PlantState {
    Eigen::Vector2d applied = tau;
    if (disturbed) applied += disturbance_torque(scenario.disturbance, time);
    PlantState dx;
    plant_rates(inertia, s, applied, dx);
    return dx;
  };
  const SinCos elbow = sin_cos(c.x[1]);
  PlantState p;
  p << c.x, elbow.cos, elbow.sin;
  for (int i = 0; i < o.substeps; ++i) p = rk4_step(rhs, t + i * h, p, h);
  c.x = p.head<4>();
  ++c.k;
}

template <class Out>
bool Simulation::run(Out& out, std::int64_t max_samples, const ProgressHook& hook) {
  if (ended_) return false;
  const std::int64_t before = static_cast<std::int64_t>(out.size());
  Cursor c = cursor_;
  Eigen::Vector2d tau;
  // A pause only before instant k is looked at: the state is that of t_k.
  if (lagged_) {
    while (static_cast<std::int64_t>(out.size()) - before < max_samples &&
           instant(c, out, hook, tau)) {
      lagged_hold(c, tau);
    }
  } else {
    while (static_cast<std::int64_t>(out.size()) - before < max_samples &&
           instant(c, out, hook, tau)) {
      hold(c, tau);
    }
  }
  cursor_ = c;
  report_end(hook);
  return !ended_;
}

void Simulation::report_end(const ProgressHook& hook) const {
  if (ended_ && hook && outcome_ == Outcome::kSucceeded) hook(1.0);
}

LoopShape loop_shape(const Scenario& scenario) {
  const Disturbance& d = scenario.disturbance;
  return {scenario.simulation.control_period, scenario.simulation.substeps,
          d.constant.squaredNorm() > 0.0 ||
              (d.amplitude.squaredNorm() > 0.0 && d.frequency > 0.0),
          scenario.actuator.lagged()};
}

bool can_advance_together(const Simulation& a, const Simulation& b) {
  return !a.ended_ && !b.ended_ && a.cursor_.k == b.cursor_.k &&
         loop_shape(a.scenario_).pairs_with(loop_shape(b.scenario_));
}

namespace {

// One value of each of two runs: a lane each, one SSE2 register, so that rk4_step's vector
// arithmetic is per lane.
using Lanes = Eigen::Array2d;

InertiaConstants<Lanes> lanes_of(const InertiaConstants<double>& a,
                                 const InertiaConstants<double>& b) {
  return {Lanes(a.l1l2m2, b.l1l2m2), Lanes(a.m22, b.m22), Lanes(a.m11_0, b.m11_0),
          Lanes(a.f1, b.f1), Lanes(a.f2, b.f2)};
}

}  // namespace

void advance_together(Simulation& a, Trace& out_a, const ProgressHook& hook_a, Simulation& b,
                      Trace& out_b, const ProgressHook& hook_b) {
  if (!can_advance_together(a, b)) return;
  if (a.lagged_) {
    Simulation::advance_pair<true>(a, out_a, hook_a, b, out_b, hook_b);
  } else {
    Simulation::advance_pair<false>(a, out_a, hook_a, b, out_b, hook_b);
  }
}

template <bool kLagged>
void Simulation::advance_pair(Simulation& a, Trace& out_a, const ProgressHook& hook_a,
                              Simulation& b, Trace& out_b, const ProgressHook& hook_b) {
  // Two states lane by lane: column i is component i of the state (PlantState, then tau_a
  // when lagged), row l lane l, so each column is one SSE2 register.
  using States = Eigen::Matrix<double, 2, kLagged ? 8 : 6>;
  const SimulationOptions& o = a.scenario_.simulation;
  const double h = o.control_period / o.substeps;
  const InertiaConstants<Lanes> inertia =
      lanes_of(inertia_constants(a.plant_), inertia_constants(b.plant_));
  // The lag's factors per joint, lane by lane; a lane without a rate limit clamps to ±inf,
  // which leaves every finite rate as it is (the scalar run does not clamp).
  constexpr double kNoLimit = std::numeric_limits<double>::infinity();
  const auto limit = [&](const Simulation& run, Eigen::Index joint) {
    const std::optional<Eigen::Vector2d>& r = run.scenario_.actuator.rate_limit;
    return r ? (*r)[joint] : kNoLimit;
  };
  const Lanes inverse_t1(a.inverse_t_[0], b.inverse_t_[0]);
  const Lanes inverse_t2(a.inverse_t_[1], b.inverse_t_[1]);
  const Lanes limit1(limit(a, 0), limit(b, 0));
  const Lanes limit2(limit(a, 1), limit(b, 1));
  Cursor ca = a.cursor_;
  Cursor cb = b.cursor_;
  Eigen::Vector2d tau_a;
  Eigen::Vector2d tau_b;
  while (true) {
    const bool more_a = a.instant(ca, out_a, hook_a, tau_a);
    const bool more_b = b.instant(cb, out_b, hook_b, tau_b);
    if (!more_a || !more_b) {
      // The one still running has looked at instant k: it integrates that interval and
      // pauses at k + 1, where its advance() goes on.
      if (more_a) kLagged ? a.lagged_hold(ca, tau_a) : a.hold(ca, tau_a);
      if (more_b) kLagged ? b.lagged_hold(cb, tau_b) : b.hold(cb, tau_b);
      break;
    }
    // The torque at the actuator (held), or acting on the arm when there is no lag.
    const Lanes u1(tau_a[0], tau_b[0]);
    const Lanes u2(tau_a[1], tau_b[1]);
    // As Simulation::hold() and lagged_hold(), lane by lane (no disturbance:
    // can_advance_together()).
    const auto rhs = [&](double, const States& s) __attribute__((always_inline)) -> States {
      States dx;
      Lanes ddq1;
      Lanes ddq2;
      if constexpr (kLagged) {
        joint_accelerations<Lanes>(inertia, s.col(4).array(), s.col(5).array(),
                                   s.col(2).array(), s.col(3).array(), s.col(6).array(),
                                   s.col(7).array(), ddq1, ddq2);
        dx.col(6) = ((u1 - s.col(6).array()) * inverse_t1).max(-limit1).min(limit1).matrix();
        dx.col(7) = ((u2 - s.col(7).array()) * inverse_t2).max(-limit2).min(limit2).matrix();
      } else {
        joint_accelerations<Lanes>(inertia, s.col(4).array(), s.col(5).array(),
                                   s.col(2).array(), s.col(3).array(), u1, u2, ddq1, ddq2);
      }
      dx.col(0) = s.col(2);
      dx.col(1) = s.col(3);
      dx.col(2) = ddq1.matrix();
      dx.col(3) = ddq2.matrix();
      dx.col(4) = (-s.col(5).array() * s.col(3).array()).matrix();
      dx.col(5) = (s.col(4).array() * s.col(3).array()).matrix();
      return dx;
    };
    const SinCos elbow_a = sin_cos(ca.x[1]);
    const SinCos elbow_b = sin_cos(cb.x[1]);
    States p;
    if constexpr (kLagged) {
      p.row(0) << ca.x.transpose(), elbow_a.cos, elbow_a.sin, ca.tau_a.transpose();
      p.row(1) << cb.x.transpose(), elbow_b.cos, elbow_b.sin, cb.tau_a.transpose();
    } else {
      p.row(0) << ca.x.transpose(), elbow_a.cos, elbow_a.sin;
      p.row(1) << cb.x.transpose(), elbow_b.cos, elbow_b.sin;
    }
    const double t = detail::instant_time(ca.k, o.control_period);
    for (int i = 0; i < o.substeps; ++i) p = rk4_step(rhs, t + i * h, p, h);
    ca.x = p.row(0).template head<4>().transpose();
    cb.x = p.row(1).template head<4>().transpose();
    if constexpr (kLagged) {
      ca.tau_a = p.row(0).template tail<2>().transpose();
      cb.tau_a = p.row(1).template tail<2>().transpose();
    }
    ++ca.k;
    ++cb.k;
  }
  a.cursor_ = ca;
  b.cursor_ = cb;
  a.report_end(hook_a);
  b.report_end(hook_b);
}

Result result_of(const Simulation& run, Trace trace) {
  const SimulationOptions& o = run.scenario_.simulation;
  Result result;
  result.outcome = run.outcome();
  result.message = run.message();
  result.trace = std::move(trace);
  result.metrics = compute_metrics(result.trace, {o.reach_threshold, o.chattering_cutoff});
  return result;
}

Result simulate(const Scenario& scenario, const ProgressHook& hook, const DesiredPath* desired) {
  Simulation run(scenario, desired);
  Trace trace(static_cast<std::size_t>(scenario.sample_count()), scenario.channel_count());
  run.advance(trace, std::numeric_limits<std::int64_t>::max(), hook);
  return result_of(run, std::move(trace));
}

std::array<Result, 2> simulate_pair(const Scenario& a, const Scenario& b,
                                    const ProgressHook& hook_a, const ProgressHook& hook_b,
                                    const DesiredPath* desired_a, const DesiredPath* desired_b) {
  Simulation run_a(a, desired_a);
  Simulation run_b(b, desired_b);
  Trace trace_a(static_cast<std::size_t>(a.sample_count()), a.channel_count());
  Trace trace_b(static_cast<std::size_t>(b.sample_count()), b.channel_count());
  advance_together(run_a, trace_a, hook_a, run_b, trace_b, hook_b);
  const auto all = std::numeric_limits<std::int64_t>::max();
  run_a.advance(trace_a, all, hook_a);
  run_b.advance(trace_b, all, hook_b);
  return {result_of(run_a, std::move(trace_a)), result_of(run_b, std::move(trace_b))};
}

}  // namespace smcsim
