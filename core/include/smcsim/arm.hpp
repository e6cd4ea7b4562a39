#pragma once

#include <Eigen/Core>

namespace smcsim {

/// Parameters of the planar two-link arm (model notes, "Plant"): revolute joints, point masses
/// m1 at the elbow and m2 at the tip, links of length l1 and l2, horizontal plane (no
/// gravity), optional viscous friction F = diag(f1, f2). Immutable once built: share it
/// read-only between runs; every function below takes the state explicitly.
struct ArmModel {
  double m1 = 10.0;                                    ///< kg, mass at the end of link 1
  double m2 = 1.0;                                     ///< kg, mass at the tip
  double l1 = 1.0;                                     ///< m, length of link 1
  double l2 = 1.0;                                     ///< m, length of link 2
  Eigen::Vector2d friction = Eigen::Vector2d::Zero();  ///< N·m·s/rad, (f1, f2) >= 0

  /// Throws InputError ("/robot/...") unless masses and lengths are finite and > 0 and the
  /// friction coefficients finite and >= 0.
  void validate() const;
};

/// The same arm carrying `payload` kg at the tip (added to m2): the plant that is simulated
/// when it differs from the nominal model the controller is designed for.
ArmModel with_payload(const ArmModel& model, double payload);

/// M(q), kg·m² (model notes): m22 = l2² m2, m12 = m21 = m22 + l1 l2 m2 cos q2,
/// m11 = l1² (m1 + m2) + 2 m12 - m22. Symmetric positive definite; depends on q2 only.
Eigen::Matrix2d mass_matrix(const ArmModel& model, const Eigen::Vector2d& q);

/// Vm(q, dq), kg·m²/s, with h = l1 l2 m2 sin q2:
/// Vm = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]. Satisfies yᵀ(Ṁ - 2 Vm)y = 0 (paper eq. 7).
Eigen::Matrix2d coriolis_matrix(const ArmModel& model, const Eigen::Vector2d& q,
                                const Eigen::Vector2d& dq);

/// N(q, dq) = Vm dq = [-h (2 dq1 dq2 + dq2²), h dq1²], N·m (the paper's sign typo fixed).
Eigen::Vector2d bias(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq);

/// q'' = M⁻¹ (tau - N(q, dq) - F dq), rad/s², where tau (N·m) is every torque acting on the
/// joints (control plus disturbance). Closed-form 2x2 solve, no allocation.
Eigen::Vector2d forward_dynamics(const ArmModel& model, const Eigen::Vector2d& q,
                                 const Eigen::Vector2d& dq, const Eigen::Vector2d& tau);

/// cos q2 and sin q2: the only way M and N depend on q.
struct ElbowTrig {
  double cos_q2 = 1.0;
  double sin_q2 = 0.0;
};

/// forward_dynamics with cos q2 and sin q2 already computed. Inline: it is the innermost call
/// of every RK4 stage.
inline Eigen::Vector2d forward_dynamics(const ArmModel& model, const ElbowTrig& trig,
                                        const Eigen::Vector2d& dq, const Eigen::Vector2d& tau) {
  const double l1l2m2 = model.l1 * model.l2 * model.m2;
  const double m22 = model.l2 * model.l2 * model.m2;
  const double m12 = m22 + l1l2m2 * trig.cos_q2;
  const double m11 = model.l1 * model.l1 * (model.m1 + model.m2) + 2.0 * m12 - m22;
  // M⁻¹ first: it depends on q2 only, so in an RK4 stage it is ready before the rates are,
  // and the chain from dq to q'' is two products and a sum.
  // det M = l1² l2² m2 (m1 + m2 sin² q2) > 0 for positive masses and lengths.
  const double inv_det = 1.0 / (m11 * m22 - m12 * m12);
  const double a11 = m22 * inv_det;
  const double a12 = -m12 * inv_det;
  const double a22 = m11 * inv_det;
  const double h = l1l2m2 * trig.sin_q2;
  // tau - N - F dq, with N = [-h dq2 (2 dq1 + dq2), h dq1²].
  const double r0 = (tau[0] - model.friction[0] * dq[0]) + (h * dq[1]) * (2.0 * dq[0] + dq[1]);
  const double r1 = (tau[1] - model.friction[1] * dq[1]) - (h * dq[0]) * dq[0];
  return {a11 * r0 + a12 * r1, a12 * r0 + a22 * r1};
}

/// ½ dqᵀ M(q) dq, J. Conserved when tau = 0 and F = 0.
double kinetic_energy(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq);

}  // namespace smcsim
