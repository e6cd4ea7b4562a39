#include "smcsim/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "smcsim/errors.hpp"
#include "smcsim/trig.hpp"

namespace smcsim {

Eigen::Vector2d forward_kinematics(const ArmModel& model, const Eigen::Vector2d& q) {
  const LinkAngles a = link_angles(q);
  return {model.l1 * a.c1 + model.l2 * a.c12, model.l1 * a.s1 + model.l2 * a.s12};
}

LinkAngles link_angles(const Eigen::Vector2d& q) {
  const SinCos t1 = sin_cos(q[0]);
  const SinCos t12 = sin_cos(q[0] + q[1]);
  return {t1.sin, t1.cos, t12.sin, t12.cos};
}

Eigen::Matrix2d jacobian(const ArmModel& model, const Eigen::Vector2d& q) {
  return jacobian(model, link_angles(q));
}

Eigen::Matrix2d jacobian(const ArmModel& model, const LinkAngles& a) {
  Eigen::Matrix2d j;
  j << -model.l1 * a.s1 - model.l2 * a.s12, -model.l2 * a.s12,  //
      model.l1 * a.c1 + model.l2 * a.c12, model.l2 * a.c12;
  return j;
}

Eigen::Matrix2d jacobian_dot(const ArmModel& model, const Eigen::Vector2d& q,
                             const Eigen::Vector2d& dq) {
  return jacobian_dot(model, link_angles(q), dq);
}

Eigen::Matrix2d jacobian_dot(const ArmModel& model, const LinkAngles& a,
                             const Eigen::Vector2d& dq) {
  const double w12 = dq[0] + dq[1];
  Eigen::Matrix2d jd;
  jd << -model.l1 * a.c1 * dq[0] - model.l2 * a.c12 * w12, -model.l2 * a.c12 * w12,  //
      -model.l1 * a.s1 * dq[0] - model.l2 * a.s12 * w12, -model.l2 * a.s12 * w12;
  return jd;
}

Eigen::Vector2d inverse_kinematics(const ArmModel& model, const Eigen::Vector2d& p, Elbow elbow) {
  return solve_inverse_kinematics(model, p, elbow).q;
}

namespace {

// The IK geometry (model notes): q2 and the link angles' sines and cosines; q1 is left to the
// caller, who takes it by the notes' formula or on a reference branch.
struct ElbowSolution {
  double q2;
  double k1, k2;  // l1 + l2 C, l2 D
  LinkAngles angles;
};

ElbowSolution solve_elbow(const ArmModel& model, const Eigen::Vector2d& p, Elbow elbow) {
  const double l1 = model.l1;
  const double l2 = model.l2;
  const double r2 = p.squaredNorm();
  const double c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
  const auto where = [&] { return "(" + format_number(p[0]) + ", " + format_number(p[1]) + ") m"; };
  // The round-off in C is a few ulps of 1: tolerate it, then treat what is left as exact.
  constexpr double kRoundOff = 1e-12;
  if (!std::isfinite(c) || std::abs(c) > 1.0 + kRoundOff) {
    throw KinematicsError(KinematicsError::Kind::kUnreachable,
                          "point " + where() + " is out of reach: its distance " +
                              format_number(p.norm()) + " m from the base is outside [" +
                              format_number(std::abs(l1 - l2)) + ", " + format_number(l1 + l2) +
                              "] m");
  }
  const double d_abs = std::sqrt(std::max(0.0, 1.0 - c * c));
  const double singular_r = kSingularSinQ2 * (l1 + l2);
  if (d_abs < kSingularSinQ2 || r2 < singular_r * singular_r) {
    throw KinematicsError(KinematicsError::Kind::kSingular,
                          "point " + where() +
                              " is a singular pose (arm fully stretched, "
                              "folded, or tip at the base): the Jacobian is not invertible there");
  }
  const double d = elbow == Elbow::kDown ? d_abs : -d_abs;
  // (C, D) is (cos q2, sin q2) to round-off: no need to evaluate them again.
  const double k1 = l1 + l2 * c;
  const double k2 = l2 * d;
  const double inv_r2 = 1.0 / r2;
  const double c1 = (p[0] * k1 + p[1] * k2) * inv_r2;
  const double s1 = (p[1] * k1 - p[0] * k2) * inv_r2;
  return {std::atan2(d, c), k1, k2, {s1, c1, s1 * c + c1 * d, c1 * c - s1 * d}};
}

}  // namespace

JointSolution solve_inverse_kinematics(const ArmModel& model, const Eigen::Vector2d& p,
                                       Elbow elbow) {
  const ElbowSolution e = solve_elbow(model, p, elbow);
  const double q1 = std::atan2(p[1], p[0]) - std::atan2(e.k2, e.k1);
  return {{q1, e.q2}, e.angles};
}

JointSolution solve_inverse_kinematics(const ArmModel& model, const Eigen::Vector2d& p,
                                       Elbow elbow, double q1_reference) {
  const ElbowSolution e = solve_elbow(model, p, elbow);
  const double q1 = unwrap_angle(std::atan2(e.angles.s1, e.angles.c1), q1_reference);
  return {{q1, e.q2}, e.angles};
}

double unwrap_angle(double angle, double reference) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  return angle + kTwoPi * std::round((reference - angle) / kTwoPi);
}

}  // namespace smcsim
