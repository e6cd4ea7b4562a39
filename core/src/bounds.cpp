#include "smcsim/bounds.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

#include "smcsim/errors.hpp"

namespace smcsim {
namespace {

// The field to blame when the bounds overflow: ξ when the sufficient value is finite without
// it; the trajectory when the arm's inertia is finite but the path's rates are not (a tiny
// period); else the mass or length farthest from 1 in orders of magnitude (their products are
// what overflows).
std::string overflowing_field(const ArmModel& model, const Bounds& b) {
  const bool arm_finite = std::isfinite(b.m_plus) && std::isfinite(b.m_minus) && b.m_minus > 0.0;
  if (arm_finite && std::isfinite(b.n_plus) && std::isfinite(b.a_plus) &&
      std::isfinite(b.m_plus * (b.n_plus / b.m_minus + b.a_plus))) {
    return "/xi";
  }
  if (arm_finite && (!std::isfinite(b.a_plus) || !std::isfinite(b.n_plus))) {
    return "/trajectory";
  }
  const std::pair<const char*, double> fields[] = {
      {"/robot/m1", model.m1}, {"/robot/m2", model.m2}, {"/robot/l1", model.l1},
      {"/robot/l2", model.l2}};
  const auto* worst = &fields[0];
  for (const auto& f : fields) {
    if (std::abs(std::log(f.second)) > std::abs(std::log(worst->second))) worst = &f;
  }
  return worst->first;
}

}  // namespace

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
  // Masses, lengths or a margin so large (or so small) that M or the sufficient value leave the
  // doubles: no number to answer with, rather than an infinity or a NaN reported as a bound.
  if (!std::isfinite(b.tau0_min) || !(b.m_minus > 0.0)) {
    const std::string field = overflowing_field(model, b);
    throw InputError(field, "the bounds overflow a double (m_plus = " + format_number(b.m_plus) +
                                ", m_minus = " + format_number(b.m_minus) + ", tau0_min = " +
                                format_number(b.tau0_min) + "): " + field.substr(1) +
                                " is too large or too small for them");
  }
  return b;
}

}  // namespace smcsim
