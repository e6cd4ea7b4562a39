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

/// The constants of the dynamics, for one arm (T = double) or for several arms evaluated
/// together, one per SIMD lane (T = Eigen::Array2d: simulate_pair()).
template <class T>
struct InertiaConstants {
  T l1l2m2;  ///< kg·m², l1 l2 m2
  T m22;     ///< kg·m², l2² m2
  T m11_0;   ///< kg·m², l1² (m1 + m2)
  T f1;      ///< N·m·s/rad
  T f2;      ///< N·m·s/rad
};
inline InertiaConstants<double> inertia_constants(const ArmModel& model) {
  return {model.l1 * model.l2 * model.m2, model.l2 * model.l2 * model.m2,
          model.l1 * model.l1 * (model.m1 + model.m2), model.friction[0], model.friction[1]};
}

/// q'' = M⁻¹ (tau - N - F dq) from cos q2 and sin q2, written once for every scalar type T
/// (double, or a SIMD register of lanes): each lane is the same IEEE operations in the same
/// order as the scalar, so its result is bit for bit that of the arm alone.
template <class T>
[[gnu::always_inline]] inline void joint_accelerations(const InertiaConstants<T>& k,
                                                       const T& cos_q2, const T& sin_q2,
                                                       const T& dq1, const T& dq2, const T& tau1,
                                                       const T& tau2, T& ddq1, T& ddq2) {
  const T m12 = k.m22 + k.l1l2m2 * cos_q2;
  const T m11 = k.m11_0 + 2.0 * m12 - k.m22;
  // M⁻¹ first: it depends on q2 only, so in an RK4 stage it is ready before the rates are,
  // and the chain from dq to q'' is two products and a sum.
  // det M = l1² l2² m2 (m1 + m2 sin² q2) > 0 for positive masses and lengths.
  const T inv_det = 1.0 / (m11 * k.m22 - m12 * m12);
  const T a11 = k.m22 * inv_det;
  const T a12 = -m12 * inv_det;
  const T a22 = m11 * inv_det;
  const T h = k.l1l2m2 * sin_q2;
  // tau - N - F dq, with N = [-h dq2 (2 dq1 + dq2), h dq1²].
  const T r0 = (tau1 - k.f1 * dq1) + (h * dq2) * (2.0 * dq1 + dq2);
  const T r1 = (tau2 - k.f2 * dq2) - (h * dq1) * dq1;
  ddq1 = a11 * r0 + a12 * r1;
  ddq2 = a12 * r0 + a22 * r1;
}

/// forward_dynamics with cos q2 and sin q2 already computed. Inline: it is the innermost call
/// of every RK4 stage.
inline Eigen::Vector2d forward_dynamics(const ArmModel& model, const ElbowTrig& trig,
                                        const Eigen::Vector2d& dq, const Eigen::Vector2d& tau) {
  Eigen::Vector2d ddq;
  joint_accelerations(inertia_constants(model), trig.cos_q2, trig.sin_q2, dq[0], dq[1], tau[0],
                      tau[1], ddq[0], ddq[1]);
  return ddq;
}

/// ½ dqᵀ M(q) dq, J. Conserved when tau = 0 and F = 0.
double kinetic_energy(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq);

}  // namespace smcsim
