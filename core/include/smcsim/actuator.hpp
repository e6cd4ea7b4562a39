#pragma once
// The actuator: what turns the controller's torque command into the torque the arm receives.
// A transport delay of whole control periods, then a first-order lag per joint with an optional
// rate limit. Plain data with validate(), and the pure functions the simulator integrates.

#include <optional>

#include <Eigen/Core>

namespace smcsim {

/// Longest transport delay a job may ask for, control periods.
inline constexpr int kMaxDelayPeriods = 1000;

/// A drive per joint between the controller and the arm.
///
///   command at the actuator:  u(t) = tau_c,k-d  for t_k <= t < t_k+1   (0 while k < d)
///   applied torque:           dtau_a,i/dt = clamp((u_i - tau_a,i) / T_i, -r_i, r_i),  T_i > 0
///                             tau_a,i = u_i                                           T_i = 0
///
/// with tau_a(0) = 0 on a lagged joint. The default (T = 0, d = 0, no rate limit) is the ideal
/// actuator of the paper's first design step: the arm receives the command as it is computed.
struct Actuator {
  Eigen::Vector2d time_constant{0.0, 0.0};  ///< T_i, s, >= 0 (0: no lag on that joint)
  int delay_periods = 0;                    ///< d, control periods, 0..kMaxDelayPeriods
  std::optional<Eigen::Vector2d> rate_limit;  ///< r_i, N·m/s, > 0; needs T_i > 0 on both joints

  /// Throws InputError ("/actuator/...") for a value outside its range, a rate limit on a
  /// joint without lag, or a delay above kMaxDelayPeriods.
  void validate() const;
  /// Whether the arm receives the command unchanged, at once (the default).
  [[nodiscard]] bool ideal() const {
    return delay_periods == 0 && !lagged() && !rate_limit;
  }
  /// Whether either joint has a lag (T_i > 0): the applied torque is then part of the state
  /// integrated within a hold interval.
  [[nodiscard]] bool lagged() const {
    return time_constant[0] > 0.0 || time_constant[1] > 0.0;
  }
};

/// dtau_a/dt of the lag, N·m/s, for the command `u` at the actuator and the applied torque
/// `tau_a`; 0 on a joint without lag (its torque follows u at the control instant).
[[gnu::always_inline]] inline Eigen::Vector2d actuator_rate(const Actuator& actuator,
                                                            const Eigen::Vector2d& inverse_t,
                                                            const Eigen::Vector2d& u,
                                                            const Eigen::Vector2d& tau_a) {
  Eigen::Vector2d rate = (u - tau_a).cwiseProduct(inverse_t);
  if (actuator.rate_limit) rate = rate.cwiseMax(-*actuator.rate_limit).cwiseMin(*actuator.rate_limit);
  return rate;
}

/// 1 / T_i, 1/s, and 0 where T_i = 0: the factor actuator_rate() takes.
Eigen::Vector2d inverse_time_constants(const Actuator& actuator);

}  // namespace smcsim
