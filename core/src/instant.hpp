#pragma once
// What simulate() computes at a control instant, apart from integrating: one definition shared
// with TraceReplay, so that a replayed sample is the recorded one by construction.

#include <cstdint>

#include <Eigen/Core>

#include "smcsim/desired_path.hpp"
#include "smcsim/kinematics.hpp"
#include "smcsim/simulator.hpp"
#include "smcsim/trace.hpp"

namespace smcsim::detail {

/// t_k from the index, not by accumulation, so the grid does not drift.
inline double instant_time(std::int64_t k, double ts) { return static_cast<double>(k) * ts; }

/// The desired state at control instant k > 0, q_d1 on instant k - 1's branch (continuous
/// where atan2 wraps at ±π). A shared path holds exactly these states.
inline DesiredState next_desired(const Scenario& scenario, const DesiredPath* desired,
                                 std::int64_t k, const DesiredState& previous) {
  return desired != nullptr
             ? desired->at(k)
             : desired_state(scenario.robot, scenario.trajectory,
                             instant_time(k, scenario.simulation.control_period), previous.q[0]);
}

/// The first desired state, at t = 0.
inline DesiredState first_desired(const Scenario& scenario, const DesiredPath* desired) {
  return desired != nullptr ? desired->at(0)
                            : desired_state(scenario.robot, scenario.trajectory, 0.0);
}

/// The recorded sample of an instant, in Channel order.
inline Sample make_sample(double t, const Eigen::Vector2d& q, const Eigen::Vector2d& dq,
                          const DesiredState& d, const ControlOutput& u,
                          const Eigen::Vector2d& tau, const Eigen::Vector2d& tip) {
  return {t,      q[0],   q[1],   dq[0],  dq[1],  d.q[0], d.q[1], d.dq[0], d.dq[1],
          u.s[0], u.s[1], tau[0], tau[1], tip[0], tip[1], d.x[0], d.x[1]};
}

/// The channels past kIdealChannelCount: the command and what the controller read.
inline void add_measured(Sample& sample, const Eigen::Vector2d& command,
                         const Eigen::Vector2d& q_m, const Eigen::Vector2d& dq_m) {
  sample[static_cast<std::size_t>(Channel::kTauCmd1)] = command[0];
  sample[static_cast<std::size_t>(Channel::kTauCmd2)] = command[1];
  sample[static_cast<std::size_t>(Channel::kQ1Meas)] = q_m[0];
  sample[static_cast<std::size_t>(Channel::kQ2Meas)] = q_m[1];
  sample[static_cast<std::size_t>(Channel::kDq1Meas)] = dq_m[0];
  sample[static_cast<std::size_t>(Channel::kDq2Meas)] = dq_m[1];
}

}  // namespace smcsim::detail
