#pragma once
// The sensor: what the controller sees of the arm's state. Encoder quantisation, seeded
// Gaussian noise, and the velocity the controller reads (the true one, or a difference of the
// measured angles), optionally low-pass filtered. Plain data with validate(), a per-run state and
// one pure step per control instant.

#include <cstdint>
#include <optional>

#include <Eigen/Core>

namespace smcsim {

/// How the controller obtains the joint velocities.
enum class VelocityEstimate {
  kExact,       ///< dq_m = dq (plus noise, if any): a tachometer
  kDifference,  ///< dq_m,k = (q_m,k - q_m,k-1) / Ts, dq_m,0 = dq(0): an encoder alone
};

/// Zero-mean Gaussian measurement noise, deterministic from the seed (sensor_noise()).
struct SensorNoise {
  Eigen::Vector2d q{0.0, 0.0};   ///< σ of q_m, rad, >= 0, added after quantisation
  Eigen::Vector2d dq{0.0, 0.0};  ///< σ of dq_m, rad/s, >= 0, with VelocityEstimate::kExact only
  std::optional<std::uint64_t> seed;  ///< required when any σ > 0; at most kMaxNoiseSeed
  [[nodiscard]] bool any() const { return (q.array() > 0.0).any() || (dq.array() > 0.0).any(); }
};

/// Largest seed: every integer up to it is exact in a JSON number (2^53).
inline constexpr std::uint64_t kMaxNoiseSeed = std::uint64_t{1} << 53;

/// The measurement the control law reads at t_k (the model notes' q and dq become q_m, dq_m):
///
///   q_m,k  = r ⊙ round(q_k / r) + σ_q ⊙ n_q,k                   (r_i = 0: no quantisation)
///   v_k    = dq_k + σ_dq ⊙ n_dq,k                 (kExact)
///          = (q_m,k - q_m,k-1) / Ts, v_0 = dq(0)    (kDifference)
///   dq_m,k = v_k                                   (no cutoff)
///          = dq_m,k-1 + α (v_k - dq_m,k-1), dq_m,0 = v_0,  α = 1 - exp(-2π f_c Ts)
///
/// n_·,k are independent standard normal numbers, a function of (seed, k, channel) alone, so a
/// run gives the same bits alone, in a pair or simulated again.
struct Sensor {
  Eigen::Vector2d resolution{0.0, 0.0};  ///< r_i, rad, >= 0 (2π / 2^16 for a 16-bit encoder)
  VelocityEstimate velocity = VelocityEstimate::kExact;
  std::optional<double> velocity_cutoff;  ///< f_c, Hz, > 0 and below the Nyquist 1 / (2 Ts)
  SensorNoise noise;

  /// Throws InputError ("/sensor/...") for a value outside its range, a cutoff at or above the
  /// Nyquist frequency of `control_period` (s), noise without a seed, or velocity noise with the
  /// difference estimate (it would not be used).
  void validate(double control_period) const;
  /// Whether the controller reads the true state (the default).
  [[nodiscard]] bool ideal() const {
    return resolution[0] == 0.0 && resolution[1] == 0.0 &&
           velocity == VelocityEstimate::kExact && !velocity_cutoff && !noise.any();
  }
};

/// What the sensor delivers at a control instant.
struct Measurement {
  Eigen::Vector2d q;   ///< rad
  Eigen::Vector2d dq;  ///< rad/s
};

/// What the sensor remembers between instants (the last q_m and velocity estimate).
struct SensorState {
  Eigen::Vector2d q_m = Eigen::Vector2d::Zero();   ///< rad, q_m,k-1
  Eigen::Vector2d dq_m = Eigen::Vector2d::Zero();  ///< rad/s, dq_m,k-1
};

/// r round(x / r), rad; x itself for r = 0. Every result is an integer multiple of r.
double quantize(double x, double r);

/// A standard normal number, a pure function of (seed, k, channel): counter-based (SplitMix64
/// of the three, then Box-Muller), so no generator state is carried and any instant can be
/// drawn on its own. channel: 0, 1 for q_1, q_2; 2, 3 for dq_1, dq_2.
double standard_normal(std::uint64_t seed, std::int64_t k, unsigned channel);

/// α = 1 - exp(-2π f_c Ts) of the velocity filter, 1 without a cutoff (no filtering).
double filter_gain(const Sensor& sensor, double control_period);

/// The measurement at instant k from the true (q, dq), advancing `state`; `alpha` is
/// filter_gain(sensor, control_period). At k = 0 it also sets the state: dq(0) is the known
/// initial velocity.
Measurement measure(const Sensor& sensor, double alpha, SensorState& state, std::int64_t k,
                    const Eigen::Vector2d& q, const Eigen::Vector2d& dq, double control_period);

}  // namespace smcsim
