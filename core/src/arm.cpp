#include "smcsim/arm.hpp"

#include <cmath>
#include <string>

#include "smcsim/errors.hpp"

namespace smcsim {
namespace {

void require_positive(double value, const char* path) {
  if (!std::isfinite(value) || value <= 0.0) {
    throw InputError(path, std::string("must be a finite number > 0, got ") + format_number(value));
  }
}

}  // namespace

void ArmModel::validate() const {
  require_positive(m1, "/robot/m1");
  require_positive(m2, "/robot/m2");
  require_positive(l1, "/robot/l1");
  require_positive(l2, "/robot/l2");
  for (Eigen::Index i = 0; i < 2; ++i) {
    if (!std::isfinite(friction[i]) || friction[i] < 0.0) {
      throw InputError("/robot/friction/" + std::to_string(i),
                       "must be a finite number >= 0, got " + format_number(friction[i]));
    }
  }
}

ArmModel with_payload(const ArmModel& model, double payload) {
  ArmModel plant = model;
  plant.m2 += payload;
  return plant;
}

Eigen::Matrix2d mass_matrix(const ArmModel& model, const Eigen::Vector2d& q) {
  const double m22 = model.l2 * model.l2 * model.m2;
  const double m12 = m22 + model.l1 * model.l2 * model.m2 * std::cos(q[1]);
  const double m11 = model.l1 * model.l1 * (model.m1 + model.m2) + 2.0 * m12 - m22;
  Eigen::Matrix2d m;
  m << m11, m12, m12, m22;
  return m;
}

Eigen::Matrix2d coriolis_matrix(const ArmModel& model, const Eigen::Vector2d& q,
                                const Eigen::Vector2d& dq) {
  const double h = model.l1 * model.l2 * model.m2 * std::sin(q[1]);
  Eigen::Matrix2d vm;
  vm << -h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], 0.0;
  return vm;
}

Eigen::Vector2d bias(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq) {
  const double h = model.l1 * model.l2 * model.m2 * std::sin(q[1]);
  return {-h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]), h * dq[0] * dq[0]};
}

Eigen::Vector2d forward_dynamics(const ArmModel& model, const Eigen::Vector2d& q,
                                 const Eigen::Vector2d& dq, const Eigen::Vector2d& tau) {
  // One sin/cos pair serves both M and N: this is the innermost call of every RK4 stage.
  const double c2 = std::cos(q[1]);
  const double s2 = std::sin(q[1]);
  const double l1l2m2 = model.l1 * model.l2 * model.m2;
  const double m22 = model.l2 * model.l2 * model.m2;
  const double m12 = m22 + l1l2m2 * c2;
  const double m11 = model.l1 * model.l1 * (model.m1 + model.m2) + 2.0 * m12 - m22;
  const double h = l1l2m2 * s2;
  const double r0 = tau[0] + h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]) - model.friction[0] * dq[0];
  const double r1 = tau[1] - h * dq[0] * dq[0] - model.friction[1] * dq[1];
  // det M = l1² l2² m2 (m1 + m2 sin² q2) > 0 for positive masses and lengths.
  const double inv_det = 1.0 / (m11 * m22 - m12 * m12);
  return {(m22 * r0 - m12 * r1) * inv_det, (m11 * r1 - m12 * r0) * inv_det};
}

double kinetic_energy(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq) {
  return 0.5 * dq.dot(mass_matrix(model, q) * dq);
}

}  // namespace smcsim
