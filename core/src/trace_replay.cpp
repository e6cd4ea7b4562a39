#include "smcsim/trace_replay.hpp"

#include <stdexcept>

#include <algorithm>

#include "instant.hpp"
#include "smcsim/arm.hpp"
#include "smcsim/kinematics.hpp"
#include "smcsim/trig.hpp"

namespace smcsim {

TraceReplay::TraceReplay(const Scenario& scenario, const DesiredPath* desired)
    : scenario_(scenario),
      desired_(desired),
      plant_(with_payload(scenario.robot, scenario.payload)),
      steps_(scenario.control_steps()) {
  // The law read a measurement and the arm an actuator's torque, neither of which the state
  // alone gives back: such a trace is kept whole (trace_codec.hpp), never replayed.
  if (!scenario.ideal_loop()) {
    throw std::invalid_argument("TraceReplay: a run with an actuator or sensor section");
  }
}

std::int64_t TraceReplay::step_of(std::int64_t j) const {
  return std::min<std::int64_t>(j * scenario_.simulation.record_every, steps_);
}

Sample TraceReplay::next(const Eigen::Vector2d& q, const Eigen::Vector2d& dq) {
  const std::int64_t k = step_of(next_sample_++);
  // The desired state depends on time alone, so it is followed through the unrecorded
  // instants exactly as the run followed it.
  if (step_ < 0) {
    desired_state_ = detail::first_desired(scenario_, desired_);
    step_ = 0;
  }
  while (step_ < k) {
    ++step_;
    desired_state_ = detail::next_desired(scenario_, desired_, step_, desired_state_);
  }
  const double ts = scenario_.simulation.control_period;
  const ControlOutput u =
      control(scenario_.controller, scenario_.robot, controller_state_, q, dq, desired_state_, ts);
  const Eigen::Vector2d tau = apply_torque_limit(u.tau, scenario_.torque_limit);
  return detail::make_sample(detail::instant_time(k, ts), q, dq, desired_state_, u, tau,
                             forward_kinematics(plant_, q));
}

Eigen::Vector2d TraceReplay::predict_dq(const Sample& previous, double dt) const {
  const auto at = [&](Channel c) { return previous[static_cast<std::size_t>(c)]; };
  const Eigen::Vector2d q(at(Channel::kQ1), at(Channel::kQ2));
  const Eigen::Vector2d dq(at(Channel::kDq1), at(Channel::kDq2));
  const Eigen::Vector2d tau = Eigen::Vector2d(at(Channel::kTau1), at(Channel::kTau2)) +
                              disturbance_torque(scenario_.disturbance, at(Channel::kT));
  // The inline dynamics with our own sin_cos: the out-of-line forward_dynamics was 13 % of
  // storing a paper job. Freezing the elbow's trig over the period would save one sin_cos but
  // cost 9 kB of the paper trace's 63 kB.
  const SinCos start = sin_cos(q[1]);
  const SinCos end = sin_cos(q[1] + dt * dq[1]);
  const Eigen::Vector2d a1 = forward_dynamics(plant_, ElbowTrig{start.cos, start.sin}, dq, tau);
  const Eigen::Vector2d a2 =
      forward_dynamics(plant_, ElbowTrig{end.cos, end.sin}, dq + dt * a1, tau);
  return dq + 0.5 * dt * (a1 + a2);
}

Eigen::Vector2d TraceReplay::predict_q(const Sample& previous, const Eigen::Vector2d& dq,
                                       double dt) {
  const auto at = [&](Channel c) { return previous[static_cast<std::size_t>(c)]; };
  const Eigen::Vector2d q(at(Channel::kQ1), at(Channel::kQ2));
  const Eigen::Vector2d dq_previous(at(Channel::kDq1), at(Channel::kDq2));
  return q + 0.5 * dt * (dq_previous + dq);
}

}  // namespace smcsim
