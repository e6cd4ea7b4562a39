// Chattering predicted by harmonic balance: the relay's describing function against one joint's
// linearised loop with the actuator's lag and the command's delay (chattering.hpp).
#include "smcsim/chattering.hpp"

#include <cmath>
#include <complex>
#include <numbers>
#include <variant>

#include "smcsim/arm.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/kinematics.hpp"

namespace smcsim {
namespace {

// The phase balance's residual: positive below the root, negative above it.
double phase_residual(double w, double c, double delay, double time_constant) {
  return std::atan(w / c) - w * delay - std::atan(w * time_constant);
}

// What the law's s makes of the joint's motion at ω: s_m = -(c + jω F(jω)) q, where F is the
// velocity estimate's response to the true velocity (1 for an exact sensor): the backward
// difference (1 - e^(-jωTs)) / (jωTs) and the low-pass α / (1 - (1 - α) e^(-jωTs)), both
// evaluated on the unit circle (they are discrete-time filters). Quantisation and noise, being
// no linear part of the loop, are left out.
std::complex<double> sliding_response(const Sensor& sensor, double alpha, double ts, double c,
                                      double w) {
  const std::complex<double> jw(0.0, w);
  const std::complex<double> z_inv = std::exp(-jw * ts);
  std::complex<double> f = 1.0;
  if (sensor.velocity == VelocityEstimate::kDifference) f *= (1.0 - z_inv) / (jw * ts);
  if (sensor.velocity_cutoff) f *= alpha / (1.0 - (1.0 - alpha) * z_inv);
  return c + jw * f;
}

// The phase balance with the sensor in the loop: arg(c + jω F) - ω D - atan(ω T), positive
// below the crossover. Searched on a geometric grid up to the Nyquist frequency π / Ts (the
// loop is sampled: nothing above it exists), then bisected: its first fall through zero.
std::optional<double> sensed_crossover(const Sensor& sensor, double alpha, double ts, double c,
                                       double delay, double time_constant) {
  const auto residual = [&](double w) {
    return std::arg(sliding_response(sensor, alpha, ts, c, w)) - w * delay -
           std::atan(w * time_constant);
  };
  const double nyquist = std::numbers::pi / ts;
  double lo = 1e-3 * std::min(c, nyquist);
  if (!(residual(lo) > 0.0)) return std::nullopt;
  double hi = lo;
  while (residual(hi) > 0.0) {
    if (hi == nyquist) return std::nullopt;  // positive up to Nyquist: no balance below it
    lo = hi;
    hi = std::min(hi * 1.05, nyquist);  // the last step lands on Nyquist, not past a root
  }
  for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (residual(mid) > 0.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

std::optional<double> relay_crossover(double c, double delay, double time_constant) {
  // The residual's slope at 0 is 1/c - T - D: the zero's phase lead must beat the lags there.
  if (!(1.0 / c > time_constant + delay) || !(delay > 0.0)) return std::nullopt;
  // It is positive just above 0 and tends to -inf (D > 0): bracket the root by doubling.
  double lo = 0.0;
  double hi = 1.0 / (time_constant + delay + 1.0 / c);
  while (phase_residual(hi, c, delay, time_constant) > 0.0) {
    lo = hi;
    hi *= 2.0;
  }
  // Bisection to the double's resolution: 200 halvings are far more than the bracket needs.
  for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (phase_residual(mid, c, delay, time_constant) > 0.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

ChatteringPrediction predict_chattering(const Scenario& scenario) {
  ChatteringPrediction out;
  const auto* law = std::get_if<Componentwise>(&scenario.controller);
  if (law == nullptr) {
    out.reason = std::holds_alternative<UnitVector>(scenario.controller)
                     ? "the unit vector law couples the joints through ||s||: it is not a relay "
                       "per joint (use the componentwise law without a boundary layer)"
                     : "a continuous law (super-twisting, computed torque) has no relay to "
                       "balance";
    return out;
  }
  const Actuator& a = scenario.actuator;
  const Sensor& sensor = scenario.sensor;
  const bool exact_velocity =
      sensor.velocity == VelocityEstimate::kExact && !sensor.velocity_cutoff;
  const double ts = scenario.simulation.control_period;
  const double delay = a.delay_periods * ts + 0.5 * ts;
  const double alpha = filter_gain(scenario.sensor, ts);
  const ArmModel plant = with_payload(scenario.robot, scenario.payload);
  const Eigen::Matrix2d m =
      mass_matrix(plant, desired_state(scenario.robot, scenario.trajectory, 0.0).q);
  for (Eigen::Index j = 0; j < 2; ++j) {
    const std::string joint = "joint " + std::to_string(j + 1);
    if (law->boundary_layer[j] > 0.0) {
      out.reason += (out.reason.empty() ? "" : "; ") + joint +
                    ": a boundary layer makes the law linear near s = 0, not a relay";
      continue;
    }
    const double c = law->c[j];
    const double t = a.time_constant[j];
    if (t == 0.0 && a.delay_periods == 0 && exact_velocity) {
      out.reason += (out.reason.empty() ? "" : "; ") + joint +
                    ": nothing lags the relay (ideal actuator, exact velocity): it switches at "
                    "the sampling rate (a period of 2 control periods), set by the hold rather "
                    "than by a limit cycle";
      continue;
    }
    const std::optional<double> w = exact_velocity
                                        ? relay_crossover(c, delay, t)
                                        : sensed_crossover(sensor, alpha, ts, c, delay, t);
    if (!w) {
      out.reason += (out.reason.empty() ? "" : "; ") + joint +
                    ": the loop's phase stays below -180 degrees up to the Nyquist frequency "
                    "(1/c <= T + D with an exact sensor): no fast limit cycle, expect a slow, "
                    "large oscillation";
      continue;
    }
    // The relay's level: tau0, or the torque limit when that clips the command.
    const double level =
        scenario.torque_limit ? std::min(law->tau0[j], (*scenario.torque_limit)[j]) : law->tau0[j];
    // A rate limit below the lag's fastest slope (a switch of 2 levels through T) makes the
    // drive a different nonlinearity, which this balance does not model.
    if (a.rate_limit && t > 0.0 && (*a.rate_limit)[j] < 2.0 * level / t) {
      out.reason += (out.reason.empty() ? "" : "; ") + joint + ": the rate limit of " +
                    format_number((*a.rate_limit)[j]) + " N·m/s binds (the lag alone reaches " +
                    format_number(2.0 * level / t) +
                    " N·m/s at a switch): the drive is then no linear lag";
      continue;
    }
    const double relay = 4.0 * level / std::numbers::pi;
    // |G(jω)| = |c + jω F| / (M_jj ω² √(1 + ω² T²)): the delay changes the phase only.
    const double lag = std::sqrt(1.0 + *w * *w * t * t);
    const double gain =
        std::abs(sliding_response(scenario.sensor, alpha, ts, c, *w)) / (m(j, j) * *w * *w * lag);
    out.joints[static_cast<std::size_t>(j)] =
        JointChattering{*w / (2.0 * std::numbers::pi), relay / lag, relay * gain};
  }
  return out;
}

}  // namespace smcsim
