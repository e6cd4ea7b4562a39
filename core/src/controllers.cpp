#include "smcsim/controllers.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "overloaded.hpp"
#include "validation.hpp"
#include "smcsim/errors.hpp"

namespace smcsim {
namespace {

using detail::Overloaded;

void require(const Eigen::Vector2d& v, const char* field, bool allow_zero) {
  detail::require_each(v, std::string("/controller/") + field,
                       allow_zero ? detail::Bound::kNonNegative : detail::Bound::kPositive);
}

double sign(double x) {
  return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

}  // namespace

void validate(const Controller& controller) {
  std::visit(
      Overloaded{[](const UnitVector& u) {
                   require(u.c, "c", false);
                   if (!std::isfinite(u.tau0) || u.tau0 <= 0.0) {
                     throw InputError("/controller/tau0",
                                      "must be a finite number > 0, got " + format_number(u.tau0));
                   }
                   if (!std::isfinite(u.boundary_layer) || u.boundary_layer < 0.0) {
                     throw InputError(
                         "/controller/boundary_layer",
                         "must be a finite number >= 0, got " + format_number(u.boundary_layer));
                   }
                 },
                 [](const Componentwise& w) {
                   require(w.c, "c", false);
                   require(w.tau0, "tau0", false);
                   require(w.boundary_layer, "boundary_layer", true);
                 },
                 [](const SuperTwisting& w) {
                   require(w.c, "c", false);
                   require(w.k1, "k1", false);
                   require(w.k2, "k2", false);
                 },
                 [](const ComputedTorque& w) {
                   require(w.kp, "kp", false);
                   require(w.kd, "kd", false);
                 }},
      controller);
}

Eigen::Vector2d sliding_gains(const Controller& controller) {
  return std::visit(Overloaded{[](const ComputedTorque& w) -> Eigen::Vector2d {
                                 return w.kp.cwiseQuotient(w.kd);
                               },
                               [](const auto& law) -> Eigen::Vector2d { return law.c; }},
                    controller);
}

ControlOutput control(const Controller& controller, const ArmModel& nominal, ControllerState& state,
                      const Eigen::Vector2d& q, const Eigen::Vector2d& dq,
                      const DesiredState& desired, double hold) {
  const Eigen::Vector2d q_e = desired.q - q;
  const Eigen::Vector2d dq_e = desired.dq - dq;
  const Eigen::Vector2d s = sliding_gains(controller).cwiseProduct(q_e) + dq_e;
  const Eigen::Vector2d tau = std::visit(
      Overloaded{[&](const UnitVector& u) -> Eigen::Vector2d {
                   const double norm = s.norm();
                   const double denominator = std::max(norm, u.boundary_layer);
                   if (denominator == 0.0) return Eigen::Vector2d::Zero();
                   return (u.tau0 / denominator) * s;
                 },
                 [&](const Componentwise& w) -> Eigen::Vector2d {
                   Eigen::Vector2d out;
                   for (Eigen::Index i = 0; i < 2; ++i) {
                     const double phi = w.boundary_layer[i];
                     const double unit = phi > 0.0 ? std::clamp(s[i] / phi, -1.0, 1.0) : sign(s[i]);
                     out[i] = w.tau0[i] * unit;
                   }
                   return out;
                 },
                 [&](const SuperTwisting& w) -> Eigen::Vector2d {
                   Eigen::Vector2d out;
                   for (Eigen::Index i = 0; i < 2; ++i) {
                     const double sg = sign(s[i]);
                     out[i] = w.k1[i] * std::sqrt(std::abs(s[i])) * sg + state.v[i];
                     // Explicit Euler over the hold: v_{k+1} = v_k + Ts k2 sign(s_k).
                     state.v[i] += hold * w.k2[i] * sg;
                   }
                   return out;
                 },
                 [&](const ComputedTorque& w) -> Eigen::Vector2d {
                   const Eigen::Vector2d a =
                       desired.ddq + w.kd.cwiseProduct(dq_e) + w.kp.cwiseProduct(q_e);
                   return mass_matrix(nominal, q) * a + bias(nominal, q, dq) +
                          nominal.friction.cwiseProduct(dq);
                 }},
      controller);
  return {tau, s};
}

Eigen::Vector2d apply_torque_limit(const Eigen::Vector2d& tau,
                                   const std::optional<Eigen::Vector2d>& limit) {
  if (!limit) return tau;
  return tau.cwiseMax(-*limit).cwiseMin(*limit);
}

}  // namespace smcsim
