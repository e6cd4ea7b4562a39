#include "smcsim/bounds.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "smcsim/errors.hpp"

namespace smcsim {

MassEigenvalues mass_eigenvalues(const ArmModel& model, double q2) {
  const Eigen::Matrix2d m = mass_matrix(model, Eigen::Vector2d(0.0, q2));
  const double mean = 0.5 * (m(0, 0) + m(1, 1));
  const double half_gap = 0.5 * (m(0, 0) - m(1, 1));
  const double radius = std::hypot(half_gap, m(0, 1));
  return {mean - radius, mean + radius};
}

Bounds compute_bounds(const ArmModel& model, const Trajectory& trajectory, double xi) {
  model.validate();
  validate(trajectory);
  if (!std::isfinite(xi) || xi < 0.0) {
    throw InputError("/xi", "must be a finite number >= 0, got " + format_number(xi));
  }
  check_reachable(model, trajectory);

  Bounds b;
  const MassEigenvalues stretched = mass_eigenvalues(model, 0.0);
  const MassEigenvalues folded = mass_eigenvalues(model, std::numbers::pi);
  b.m_plus = std::max(stretched.max, folded.max);
  b.m_minus = std::min(stretched.min, folded.min);

  const double period = motion_time(trajectory);
  for (int k = 0; k <= kTrajectorySamples; ++k) {
    const double t = period * k / kTrajectorySamples;
    const DesiredState d = desired_state(model, trajectory, t);
    b.n_plus = std::max(b.n_plus, bias(model, d.q, d.dq).norm());
    b.a_plus = std::max(b.a_plus, d.ddq.norm());
    b.v_plus = std::max(b.v_plus, d.dq.norm());
  }
  b.xi = xi;
  b.tau0_min = b.m_plus * (b.n_plus / b.m_minus + b.a_plus) + xi;
  return b;
}

}  // namespace smcsim
