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
#include "smcsim/kinematics.hpp"
#include "smcsim/trig.hpp"

namespace smcsim {
namespace {

using State = Eigen::Matrix<double, 4, 1>;
// (q1, q2, dq1, dq2, cos q2, sin q2) inside a hold interval.
using PlantState = Eigen::Matrix<double, 6, 1>;

void require_finite(const Eigen::Vector2d& v, const std::string& path) {
  for (Eigen::Index i = 0; i < 2; ++i) {
    if (!std::isfinite(v[i])) throw InputError(path + "/" + std::to_string(i), "must be finite");
  }
}

void require_nonnegative(const Eigen::Vector2d& v, const std::string& path) {
  for (Eigen::Index i = 0; i < 2; ++i) {
    if (!std::isfinite(v[i]) || v[i] < 0.0) {
      throw InputError(path + "/" + std::to_string(i),
                       "must be a finite number >= 0, got " + format_number(v[i]));
    }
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
    for (Eigen::Index i = 0; i < 2; ++i) {
      const double v = (*torque_limit)[i];
      if (!std::isfinite(v) || v <= 0.0) {
        throw InputError("/torque_limit/" + std::to_string(i),
                         "must be a finite number > 0, got " + format_number(v));
      }
    }
  }
  require_finite(disturbance.constant, "/disturbance/constant");
  require_nonnegative(disturbance.amplitude, "/disturbance/amplitude");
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
  check_reachable(robot, trajectory);
}

Simulation::Simulation(const Scenario& scenario, const DesiredPath* desired)
    : scenario_(scenario), desired_(desired), plant_(), steps_(0), disturbed_(false) {
  scenario.validate();
  if (desired != nullptr && !matches(*desired, scenario)) {
    throw std::invalid_argument(
        "simulate: the desired path was computed for another nominal robot, trajectory, "
        "control_period or duration than the scenario's");
  }
  plant_ = with_payload(scenario.robot, scenario.payload);
  steps_ = scenario.control_steps();
  disturbed_ =
      scenario.disturbance.constant.squaredNorm() > 0.0 ||
      (scenario.disturbance.amplitude.squaredNorm() > 0.0 && scenario.disturbance.frequency > 0.0);
  d_ = detail::first_desired(scenario, desired);
  const SimulationOptions& o = scenario.simulation;
  x_ << o.q0.value_or(d_.q), o.dq0.value_or(d_.dq);
}

bool Simulation::advance(Trace& out, std::int64_t max_samples, const ProgressHook& hook) {
  return run(out, max_samples, hook);
}

bool Simulation::advance(std::vector<Sample>& out, std::int64_t max_samples,
                         const ProgressHook& hook) {
  return run(out, max_samples, hook);
}

template <class Out>
bool Simulation::run(Out& out, std::int64_t max_samples, const ProgressHook& hook) {
  if (ended_) return false;
  const Scenario& scenario = scenario_;
  const DesiredPath* const desired = desired_;
  const SimulationOptions& o = scenario.simulation;
  const ArmModel& nominal = scenario.robot;
  const ArmModel& plant = plant_;
  const std::int64_t steps = steps_;
  const double ts = o.control_period;
  const double h = ts / o.substeps;
  const bool disturbed = disturbed_;
  const std::int64_t poll_every = std::max<std::int64_t>(1, kHookEveryRk4Steps / o.substeps);
  // The loop's state in locals, stored back at a pause: members would be reloaded after every
  // call the compiler cannot see through (recording a sample), in the step loop's chain.
  DesiredState d = d_;
  State x = x_;
  ControllerState controller_state = controller_state_;
  std::int64_t recorded = 0;
  std::int64_t k = k_;
  for (;; ++k) {
    // A pause only here, before instant k is looked at: the state is that of t_k.
    if (recorded == max_samples) break;
    const double t = detail::instant_time(k, ts);
    const Eigen::Vector2d q = x.head<2>();
    const Eigen::Vector2d dq = x.tail<2>();
    if (!x.allFinite() || dq.cwiseAbs().maxCoeff() > kMaxJointSpeed) {
      outcome_ = Outcome::kDiverged;
      message_ = "the simulation diverged at t = " + format_number(t) +
                 " s: joint speed beyond " + format_number(kMaxJointSpeed) +
                 " rad/s or a non-finite state (gains too high for control_period?)";
      ended_ = true;
      break;
    }
    if (k > 0) d = detail::next_desired(scenario, desired, k, d);
    const ControlOutput u = control(scenario.controller, nominal, controller_state, q, dq, d, ts);
    const Eigen::Vector2d tau = apply_torque_limit(u.tau, scenario.torque_limit);
    if (k % o.record_every == 0 || k == steps) {
      out.push_back(detail::make_sample(t, q, dq, d, u, tau, forward_kinematics(plant, q)));
      ++recorded;
    }
    if (k == steps) {
      ended_ = true;
      break;
    }
    if (hook && k > 0 && k % poll_every == 0 &&
        !hook(static_cast<double>(k) / static_cast<double>(steps))) {
      outcome_ = Outcome::kCanceled;
      message_ = "canceled at t = " + format_number(t) + " s";
      ended_ = true;
      break;
    }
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
      const Eigen::Vector2d dq_s = s.segment<2>(2);
      PlantState dx;
      dx << dq_s, forward_dynamics(plant, ElbowTrig{s[4], s[5]}, dq_s, applied),
          -s[5] * dq_s[1], s[4] * dq_s[1];
      return dx;
    };
    const SinCos elbow = sin_cos(x[1]);
    PlantState p;
    p << x, elbow.cos, elbow.sin;
    for (int i = 0; i < o.substeps; ++i) p = rk4_step(rhs, t + i * h, p, h);
    x = p.head<4>();
  }
  d_ = d;
  x_ = x;
  controller_state_ = controller_state;
  k_ = k;
  if (ended_ && hook && outcome_ == Outcome::kSucceeded) hook(1.0);
  return !ended_;
}

Result simulate(const Scenario& scenario, const ProgressHook& hook, const DesiredPath* desired) {
  Simulation run(scenario, desired);
  Result result;
  result.trace.reserve(static_cast<std::size_t>(scenario.sample_count()));
  run.advance(result.trace, std::numeric_limits<std::int64_t>::max(), hook);
  result.outcome = run.outcome();
  result.message = run.message();
  const SimulationOptions& o = scenario.simulation;
  result.metrics = compute_metrics(result.trace, {o.reach_threshold, o.chattering_cutoff});
  return result;
}

}  // namespace smcsim
