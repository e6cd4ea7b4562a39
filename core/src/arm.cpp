#include "smcsim/arm.hpp"

#include <cmath>
#include <string>

#include "smcsim/errors.hpp"
#include "smcsim/trig.hpp"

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
  const double m12 = m22 + model.l1 * model.l2 * model.m2 * sin_cos(q[1]).cos;
  const double m11 = model.l1 * model.l1 * (model.m1 + model.m2) + 2.0 * m12 - m22;
  Eigen::Matrix2d m;
  m << m11, m12, m12, m22;
  return m;
}

Eigen::Matrix2d coriolis_matrix(const ArmModel& model, const Eigen::Vector2d& q,
                                const Eigen::Vector2d& dq) {
  const double h = model.l1 * model.l2 * model.m2 * sin_cos(q[1]).sin;
  Eigen::Matrix2d vm;
  vm << -h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], 0.0;
  return vm;
}

Eigen::Vector2d bias(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq) {
  const double h = model.l1 * model.l2 * model.m2 * sin_cos(q[1]).sin;
  return {-h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]), h * dq[0] * dq[0]};
}

Eigen::Vector2d forward_dynamics(const ArmModel& model, const Eigen::Vector2d& q,
                                 const Eigen::Vector2d& dq, const Eigen::Vector2d& tau) {
  const SinCos trig = sin_cos(q[1]);
  return forward_dynamics(model, ElbowTrig{trig.cos, trig.sin}, dq, tau);
}

double kinetic_energy(const ArmModel& model, const Eigen::Vector2d& q, const Eigen::Vector2d& dq) {
  return 0.5 * dq.dot(mass_matrix(model, q) * dq);
}

}  // namespace smcsim
