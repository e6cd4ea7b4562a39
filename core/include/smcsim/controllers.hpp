#pragma once

#include <optional>
#include <variant>

#include <Eigen/Core>

#include "smcsim/arm.hpp"
#include "smcsim/trajectory.hpp"

namespace smcsim {

/// Vector ("unit") sliding mode control (paper eq. 20-24, model notes):
/// s = C q_e + q_e', q_e = q_d - q, C = diag(c); tau = tau0 s / max(||s||, φ), tau = 0 at s = 0.
/// φ = 0 is the ideal law (||tau|| = tau0 whenever s ≠ 0); φ > 0 a boundary layer.
struct UnitVector {
  Eigen::Vector2d c{10.0, 10.0};  ///< 1/s, > 0
  double tau0 = 50.0;             ///< N·m, > 0
  double boundary_layer = 0.0;    ///< φ, rad/s, >= 0
};

/// Per-joint sliding mode: tau_i = tau0_i sat(s_i / φ_i), sign(s_i) when φ_i = 0.
struct Componentwise {
  Eigen::Vector2d c{10.0, 10.0};             ///< 1/s, > 0
  Eigen::Vector2d tau0{50.0, 50.0};          ///< N·m, > 0
  Eigen::Vector2d boundary_layer{0.0, 0.0};  ///< φ_i, rad/s, >= 0
};

/// Super-twisting (second-order sliding mode) per joint, in torque units, with the notes'
/// s = C q_e + q_e' (so ds/dt contains -M⁻¹ tau, and the torque pushes along +s):
/// tau_i = k1_i |s_i|^½ sign(s_i) + v_i,  v_i' = k2_i sign(s_i), v integrated over each hold.
struct SuperTwisting {
  Eigen::Vector2d c{10.0, 10.0};    ///< 1/s, > 0
  Eigen::Vector2d k1{30.0, 10.0};   ///< N·m/(rad/s)^½, > 0
  Eigen::Vector2d k2{200.0, 50.0};  ///< N·m/s, > 0
};

/// Computed torque (PD plus nominal-model feedforward), the textbook baseline:
/// tau = M̂(q) (q_d'' + kd q_e' + kp q_e) + N̂(q, dq) + F̂ dq. Its s channel uses c = kp / kd.
struct ComputedTorque {
  Eigen::Vector2d kp{100.0, 100.0};  ///< 1/s², > 0
  Eigen::Vector2d kd{20.0, 20.0};    ///< 1/s, > 0
};

/// The closed set of control laws.
using Controller = std::variant<UnitVector, Componentwise, SuperTwisting, ComputedTorque>;

/// Throws InputError ("/controller/...") for a gain outside its range (see each struct).
void validate(const Controller& controller);

/// The diagonal of C in s = C q_e + q_e' for this law (kp / kd for computed torque).
Eigen::Vector2d sliding_gains(const Controller& controller);

/// State a law carries from one control instant to the next (the super-twisting integral).
struct ControllerState {
  Eigen::Vector2d v = Eigen::Vector2d::Zero();  ///< N·m
};

/// What a law computes at one control instant.
struct ControlOutput {
  Eigen::Vector2d tau;  ///< N·m, before any torque limit
  Eigen::Vector2d s;    ///< rad/s, sliding variable
};

/// Evaluates the law at one control instant from the measured (q, dq) and the desired state;
/// `nominal` is the model the controller is designed with, `hold` the time (s) the output is
/// held, over which integral terms advance. No allocation.
ControlOutput control(const Controller& controller, const ArmModel& nominal, ControllerState& state,
                      const Eigen::Vector2d& q, const Eigen::Vector2d& dq,
                      const DesiredState& desired, double hold);

/// Per-joint saturation |tau_i| <= limit_i, N·m; identity without a limit.
Eigen::Vector2d apply_torque_limit(const Eigen::Vector2d& tau,
                                   const std::optional<Eigen::Vector2d>& limit);

}  // namespace smcsim
