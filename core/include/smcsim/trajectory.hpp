#pragma once

#include <variant>

#include <Eigen/Core>

#include "smcsim/arm.hpp"
#include "smcsim/kinematics.hpp"

namespace smcsim {

/// Cycloidal timing law shared by every path (paper eq. 19): the fraction of the path done,
/// σ(t) = (2π t/T - sin(2π t/T)) / 2π for 0 <= t <= T, 0 before, 1 after; with σ' and σ''
/// (1/s, 1/s²). It starts and ends at rest: σ'(0) = σ'(T) = 0.
struct PathProgress {
  double value = 0.0;  ///< σ, 1
  double rate = 0.0;   ///< σ', 1/s
  double accel = 0.0;  ///< σ'', 1/s²
};
PathProgress cycloidal_progress(double t, double period);

/// The same law as the circle's angle (paper eq. 19): Ψ = 2π σ = 2πt/T - sin(2πt/T), rad,
/// with Ψ' (rad/s) and Ψ'' (rad/s²); 0 before t = 0, 2π after T. Computed directly rather than
/// as 2π σ, which saves the circle two divisions per sample.
PathProgress cycloidal_angle(double t, double period);

/// Full circle (paper eq. 19): x = x0 + r cos Ψ, y = y0 - r sin Ψ, Ψ = 2π σ(t), one turn in T.
struct Circle {
  Eigen::Vector2d center{1.0, 1.0};  ///< m, (x0, y0)
  double radius = 0.5;               ///< m, > 0
  double period = 5.0;               ///< s, T > 0
  Elbow elbow = Elbow::kDown;
};

/// Straight line from `start` to `end`, p = start + σ(t) (end - start), in `duration` s.
struct Line {
  Eigen::Vector2d start{1.5, 0.5};  ///< m
  Eigen::Vector2d end{0.5, 1.5};    ///< m
  double duration = 5.0;            ///< s, T > 0
  Elbow elbow = Elbow::kDown;
};

/// The closed set of desired paths.
using Trajectory = std::variant<Circle, Line>;

/// Desired motion at one instant, in Cartesian space and (through J) in joint space.
struct DesiredState {
  Eigen::Vector2d x;    ///< m, desired tip position
  Eigen::Vector2d dx;   ///< m/s
  Eigen::Vector2d ddx;  ///< m/s²
  Eigen::Vector2d q;    ///< rad, q_d = IK(x_d)
  Eigen::Vector2d dq;   ///< rad/s, q_d' = J⁻¹ x_d'
  Eigen::Vector2d ddq;  ///< rad/s², q_d'' = J⁻¹ (x_d'' - J' q_d')
};

/// T: the time the path takes (the desired point holds still afterwards), s.
double motion_time(const Trajectory& trajectory);

/// Elbow branch the path is followed with.
Elbow elbow_of(const Trajectory& trajectory);

/// Throws InputError ("/trajectory/...") for non-finite values, radius <= 0 or T <= 0.
void validate(const Trajectory& trajectory);

/// Desired tip position, velocity and acceleration at time t (exact derivatives).
void cartesian_target(const Trajectory& trajectory, double t, Eigen::Vector2d& x,
                      Eigen::Vector2d& dx, Eigen::Vector2d& ddx);

/// Desired state at t; throws KinematicsError where the path is not regularly reachable.
/// q_d1 is in (-2π, 2π): see unwrap_angle() to follow it continuously.
DesiredState desired_state(const ArmModel& model, const Trajectory& trajectory, double t);

/// desired_state() with q_d1 on the branch nearest `qd1_reference` (rad), the previous
/// sample's when following the path: continuous across the atan2 wrap and one atan2 cheaper
/// (solve_inverse_kinematics with a reference). The simulator calls this once per period.
DesiredState desired_state(const ArmModel& model, const Trajectory& trajectory, double t,
                           double qd1_reference);

/// Margin kept from both edges of the reachable annulus, as a fraction of l1 + l2: close to
/// the edges J is near-singular and q_d' = J⁻¹ x_d' grows without bound.
inline constexpr double kReachMarginFraction = 0.01;

/// Time samples used to check and bound a trajectory over [0, T].
inline constexpr int kTrajectorySamples = 20000;

/// Checks the whole desired motion against the reachable annulus
/// |l1 - l2| + margin <= ||x_d|| <= l1 + l2 - margin, margin = kReachMarginFraction (l1 + l2),
/// exactly, from the closed-form nearest and farthest points of the path. Throws
/// InputError("/trajectory") naming the first failing time and point among kTrajectorySamples + 1
/// instants over [0, T] (or the extreme point itself when the violation falls between them).
void check_reachable(const ArmModel& model, const Trajectory& trajectory);

}  // namespace smcsim
