#pragma once
// Chattering predicted before simulating: the describing-function (harmonic balance) estimate
// of the limit cycle a relay law settles into when the actuator lags or the command is late.

#include <array>
#include <optional>
#include <string>

#include "smcsim/simulator.hpp"

namespace smcsim {

/// The predicted limit cycle of one joint.
struct JointChattering {
  double frequency = 0.0;         ///< Hz, ω / 2π
  double torque_amplitude = 0.0;  ///< N·m, first harmonic of the applied torque
  /// rad/s, first harmonic of s: a = (4 τ0 / π) |G(jω)| (the relay's N(a) = 4 τ0 / (π a))
  double s_amplitude = 0.0;
};

/// predict_chattering()'s answer: per joint, or none with the reason.
struct ChatteringPrediction {
  /// Per joint; a joint without a crossing of -180° (1/c_i <= T_i + D) has none, and
  /// `reason` says so.
  std::array<std::optional<JointChattering>, 2> joints;
  std::string reason;  ///< why a joint (or the scenario) has no prediction; empty otherwise
  [[nodiscard]] bool any() const { return joints[0] || joints[1]; }
};

/// The harmonic balance of one joint's loop, linearised about the sliding manifold with the
/// other joint and the trajectory's slow terms left out:
///
///   s = -(p + c) / (M_jj p²) · e^(-p D) / (T p + 1) · τ_c,   D = d Ts + Ts / 2
///
/// (Ts / 2: the zero-order hold's average delay), closed by the relay τ_c = τ0 sign(s), whose
/// describing function is N(a) = 4 τ0 / (π a). The phase balance arg G(jω) = -π gives
///
///   atan(ω / c) = ω D + atan(ω T),
///
/// solved for its one root ω > 0 (it exists when 1/c > T + D), and the applied torque's first
/// harmonic 4 τ0 / (π √(1 + ω² T²)). M_jj is the plant's inertia at the start of the desired
/// path (m22 is constant; m11 depends on q2).
///
/// With a velocity estimate other than the exact one, the law's s sees the velocity through the
/// sensor's filters, and the loop becomes s = -(c + p F(p)) / (M_jj p²) · ... with F the
/// backward difference (1 - z⁻¹) / (p Ts) and the low-pass α / (1 - (1 - α) z⁻¹) at
/// z = e^(p Ts): the phase balance arg(c + jω F(jω)) = ω D + atan(ω T) is then solved
/// numerically below the Nyquist frequency. Leaving F out would put the frequency 39 % too high
/// for a 100 Hz low-pass on a differenced 16-bit encoder (40.2 Hz predicted, 28.9 Hz simulated);
/// with it, 1-6 % over 36 such designs (tests/core/chattering_test.cpp). Quantisation and noise
/// are not linear parts of the loop and are left out.
///
/// Applies to the componentwise law without a boundary layer on that joint, with something
/// lagging its relay: the actuator's lag or delay, or a filtered velocity estimate. The relay's
/// level is tau0, or the torque limit where it clips the command. Otherwise none, with the
/// reason: a boundary layer is not a relay, the unit vector law couples the joints through
/// ||s||, super-twisting and computed torque are continuous, with nothing lagging the relay
/// switches at the sampling rate (a period of 2 Ts, the hold's, not a limit cycle the loop
/// chooses), and a rate limit that binds makes the drive another nonlinearity.
ChatteringPrediction predict_chattering(const Scenario& scenario);

/// ω > 0, rad/s, solving atan(ω / c) = ω D + atan(ω T), or none when 1/c <= T + D (the loop's
/// phase never returns to -180°: no fast limit cycle, expect a slow large oscillation). c 1/s,
/// D and T s.
std::optional<double> relay_crossover(double c, double delay, double time_constant);

}  // namespace smcsim
