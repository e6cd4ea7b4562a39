#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "smcsim/arm.hpp"
#include "smcsim/trajectory.hpp"

namespace smcsim {

struct Scenario;

/// The desired states of a whole run, computed once and shared read-only between every
/// simulation that follows the same path: the runs of a sweep or a study that vary the
/// controller, the plant's payload, the disturbance or the initial state, but not the nominal
/// arm, the trajectory, Ts or the duration.
///
/// Sample k holds the desired state at t_k = k Ts, k = 0..steps, computed exactly as
/// simulate() computes it in the run: desired_state(robot, trajectory, 0) at k = 0, then
/// desired_state(robot, trajectory, t_k, q_d1 of sample k - 1), so a run given the path is bit
/// for bit the run without it. Immutable once built; safe to read from any number of threads.
class DesiredPath {
 public:
  /// What the simulator reads of a desired state (DesiredState without x_d' and x_d'', which
  /// no law and no trace channel uses): 64 bytes, one cache line an instant.
  struct Sample {
    Eigen::Vector2d x;    ///< m, desired tip position (trace channels xd, yd)
    Eigen::Vector2d q;    ///< rad, q_d, with q_d1 followed from sample to sample
    Eigen::Vector2d dq;   ///< rad/s, q_d'
    Eigen::Vector2d ddq;  ///< rad/s², q_d'' (computed torque's feedforward)
  };

  /// The nominal arm, trajectory, Ts (s) and number of control periods it was computed for.
  [[nodiscard]] const ArmModel& robot() const { return robot_; }
  [[nodiscard]] const Trajectory& trajectory() const { return trajectory_; }
  [[nodiscard]] double control_period() const { return control_period_; }
  [[nodiscard]] std::int64_t steps() const { return steps_; }

  /// steps() + 1 samples, sample k at t_k = k Ts.
  [[nodiscard]] std::span<const Sample> samples() const { return samples_; }
  /// Sample k as a DesiredState (x_d' and x_d'' zero: not kept), 0 <= k <= steps().
  [[nodiscard]] DesiredState at(std::int64_t k) const;

  /// Heap bytes held by the samples.
  [[nodiscard]] std::size_t bytes() const { return samples_.capacity() * sizeof(Sample); }

 private:
  friend DesiredPath precompute_desired_path(const ArmModel& nominal, const Trajectory& trajectory,
                                             double control_period, std::int64_t steps);
  ArmModel robot_;
  Trajectory trajectory_;
  double control_period_ = 0.0;
  std::int64_t steps_ = 0;
  std::vector<Sample> samples_;
};

/// The desired states at t_k = k control_period (s), k = 0..steps, as simulate() computes them
/// for a scenario with this nominal arm, trajectory, Ts and control_steps(). About 0.1 µs and
/// 64 bytes a sample (0.5 ms and 320 kB for the paper's 5,001). Throws std::invalid_argument
/// for steps outside [1, kMaxControlSteps] or a Ts that is not finite and > 0, and
/// KinematicsError where the path is not regularly reachable (Scenario::validate() checks that
/// first).
DesiredPath precompute_desired_path(const ArmModel& nominal, const Trajectory& trajectory,
                                    double control_period, std::int64_t steps);

/// The path of the scenario's nominal robot, trajectory, Ts and control_steps().
DesiredPath precompute_desired_path(const Scenario& scenario);

/// True when `path` was computed for exactly the scenario's nominal robot, trajectory,
/// control_period and control_steps(): bit for bit, so -0.0 and 0.0 differ. The payload,
/// controller, disturbance, initial state and recording do not matter.
bool matches(const DesiredPath& path, const Scenario& scenario);

}  // namespace smcsim
