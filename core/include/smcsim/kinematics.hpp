#pragma once

#include <Eigen/Core>

#include "smcsim/arm.hpp"

namespace smcsim {

/// Elbow branch of the inverse kinematics (model notes, "Kinematics"): kDown takes D >= 0
/// (q2 >= 0, the default), kUp takes D <= 0 (q2 <= 0).
enum class Elbow { kDown, kUp };

/// Tip position, m: x = l1 cos q1 + l2 cos(q1 + q2), y = l1 sin q1 + l2 sin(q1 + q2).
Eigen::Vector2d forward_kinematics(const ArmModel& model, const Eigen::Vector2d& q);

/// sin and cos of q1 and q1 + q2: computed once, they serve J and J' together.
struct LinkAngles {
  double s1, c1, s12, c12;
};
LinkAngles link_angles(const Eigen::Vector2d& q);

/// J(q) = ∂(x, y)/∂q, m/rad. det J = l1 l2 sin q2.
Eigen::Matrix2d jacobian(const ArmModel& model, const Eigen::Vector2d& q);
Eigen::Matrix2d jacobian(const ArmModel& model, const LinkAngles& a);

/// J'(q, dq) = dJ/dt, m/(rad·s).
Eigen::Matrix2d jacobian_dot(const ArmModel& model, const Eigen::Vector2d& q,
                             const Eigen::Vector2d& dq);
Eigen::Matrix2d jacobian_dot(const ArmModel& model, const LinkAngles& a, const Eigen::Vector2d& dq);

/// |sin q2| below which a pose counts as singular for inverse kinematics (|C| = 1).
inline constexpr double kSingularSinQ2 = 1e-9;

/// Joint angles (rad) that put the tip at `p` (m):
/// C = (x² + y² - l1² - l2²) / (2 l1 l2), D = ±sqrt(1 - C²), q2 = atan2(D, C),
/// q1 = atan2(y, x) - atan2(l2 D, l1 + l2 C).
/// Throws KinematicsError (kUnreachable) when |C| > 1 and (kSingular) when the pose is
/// singular within kSingularSinQ2.
Eigen::Vector2d inverse_kinematics(const ArmModel& model, const Eigen::Vector2d& p, Elbow elbow);

/// inverse_kinematics() with the link angles' sines and cosines, from the same geometry and
/// without further trigonometry: cos q1 = (x k1 + y k2) / r², sin q1 = (y k1 - x k2) / r² with
/// k1 = l1 + l2 C, k2 = l2 D, and q1 + q2 by angle addition with (C, D) = (cos q2, sin q2).
struct JointSolution {
  Eigen::Vector2d q;
  LinkAngles angles;
};
JointSolution solve_inverse_kinematics(const ArmModel& model, const Eigen::Vector2d& p,
                                       Elbow elbow);

/// angle + 2πk for the integer k that puts it closest to `reference`, rad: keeps q_d1
/// continuous where atan2 wraps at ±π (a path crossing the negative x axis).
double unwrap_angle(double angle, double reference);

/// solve_inverse_kinematics() with q1 taken on the branch nearest `q1_reference` (rad):
/// q1 = atan2(sin q1, cos q1) + 2πk, equal to the formula above modulo 2π. For following a
/// path sample by sample, where the previous sample's q1 is the reference: one atan2 fewer.
JointSolution solve_inverse_kinematics(const ArmModel& model, const Eigen::Vector2d& p,
                                       Elbow elbow, double q1_reference);

}  // namespace smcsim
