#pragma once

#include "smcsim/arm.hpp"
#include "smcsim/trajectory.hpp"

namespace smcsim {

/// Bounds of the unit-law proof (paper eq. 4-5, 26-33, corrected in the model notes).
struct Bounds {
  double m_plus = 0.0;    ///< kg·m², max_q λmax(M(q)) = max ||M||₂
  double m_minus = 0.0;   ///< kg·m², min_q λmin(M(q)), so ||M⁻¹||₂ <= 1 / m_minus
  double n_plus = 0.0;    ///< N·m, max_t ||N(q_d, q_d')||₂ along the desired motion
  double a_plus = 0.0;    ///< rad/s², max_t ||q_d''||₂
  double v_plus = 0.0;    ///< rad/s, max_t ||q_d'||₂ (for reference; the paper's Table 4)
  double xi = 0.0;        ///< N·m, margin ξ >= 0
  double tau0_min = 0.0;  ///< N·m, m_plus (n_plus / m_minus + a_plus) + ξ
};

/// λmin and λmax of M(q) at the given q2, closed form for a symmetric 2x2 matrix, kg·m².
struct MassEigenvalues {
  double min = 0.0;
  double max = 0.0;
};
MassEigenvalues mass_eigenvalues(const ArmModel& model, double q2);

/// Bounds for `model` along `trajectory`. M is affine in cos q2, so λmax is convex and λmin
/// concave in cos q2: their extremes over the configuration space are at cos q2 = ±1, exactly.
/// n_plus, a_plus, v_plus are maxima over kTrajectorySamples + 1 instants in [0, T].
/// Throws InputError for an invalid model, trajectory or ξ, an unreachable path, or numbers
/// whose bounds overflow a double (naming the mass, length or ξ to blame).
Bounds compute_bounds(const ArmModel& model, const Trajectory& trajectory, double xi = 0.0);

}  // namespace smcsim
