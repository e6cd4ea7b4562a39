// Sensor: validation, quantisation, the counter-based Gaussian noise and the measurement step.
#include "smcsim/sensor.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include "smcsim/errors.hpp"
#include "smcsim/trig.hpp"
#include "validation.hpp"

namespace smcsim {
namespace {

// SplitMix64's finaliser (Steele, Lea, Flood 2014): a bijection of 64-bit words whose outputs
// pass BigCrush for consecutive inputs.
std::uint64_t mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// (0, 1]: the top 53 bits, plus one ulp, so that the logarithm below is finite.
double open_unit(std::uint64_t bits) {
  return (static_cast<double>(bits >> 11) + 1.0) * 0x1.0p-53;
}

}  // namespace

void Sensor::validate(double control_period) const {
  detail::require_each(resolution, "/sensor/resolution", detail::Bound::kNonNegative,
                       "rad; 0 = exact");
  if (velocity_cutoff) {
    const double f = *velocity_cutoff;
    const double nyquist = 0.5 / control_period;
    if (!std::isfinite(f) || f <= 0.0) {
      throw InputError("/sensor/velocity_cutoff",
                       "must be a finite number > 0 (Hz) or null, got " + format_number(f));
    }
    if (f >= nyquist) {
      throw InputError("/sensor/velocity_cutoff",
                       "must be below the Nyquist frequency 1 / (2 control_period) = " +
                           format_number(nyquist) + " Hz, got " + format_number(f));
    }
  }
  detail::require_each(noise.q, "/sensor/noise/q", detail::Bound::kNonNegative, "rad");
  detail::require_each(noise.dq, "/sensor/noise/dq", detail::Bound::kNonNegative, "rad/s");
  if (velocity == VelocityEstimate::kDifference && (noise.dq.array() > 0.0).any()) {
    throw InputError("/sensor/noise/dq",
                     "velocity noise applies to velocity \"exact\" only: with \"difference\" the "
                     "velocity comes from the noisy angles (set /sensor/noise/q)");
  }
  if (noise.any() && !noise.seed) {
    throw InputError("/sensor/noise/seed",
                     "noise needs a seed (an integer in [0, 2^53]): the same job must give the "
                     "same trace on every node");
  }
  if (noise.seed && *noise.seed > kMaxNoiseSeed) {
    throw InputError("/sensor/noise/seed", "must be an integer in [0, 2^53], got " +
                                               std::to_string(*noise.seed));
  }
}

double quantize(double x, double r) {
  return r > 0.0 ? r * std::round(x / r) : x;
}

double standard_normal(std::uint64_t seed, std::int64_t k, unsigned channel) {
  // Two independent words from one counter: (seed, k, channel) in distinct mixes.
  const std::uint64_t base =
      mix(seed ^ 0x9e3779b97f4a7c15ULL) ^ mix(static_cast<std::uint64_t>(k) * 4 + channel);
  const double u1 = open_unit(mix(base));
  const double u2 = open_unit(mix(base + 0x9e3779b97f4a7c15ULL));
  // Box-Muller; sin_cos is the project's own kernel, the same bits on every platform.
  return std::sqrt(-2.0 * std::log(u1)) * sin_cos(2.0 * std::numbers::pi * u2).cos;
}

double filter_gain(const Sensor& sensor, double control_period) {
  if (!sensor.velocity_cutoff) return 1.0;
  return 1.0 - std::exp(-2.0 * std::numbers::pi * *sensor.velocity_cutoff * control_period);
}

Measurement measure(const Sensor& sensor, double alpha, SensorState& state, std::int64_t k,
                    const Eigen::Vector2d& q, const Eigen::Vector2d& dq, double control_period) {
  const SensorNoise& noise = sensor.noise;
  const bool noisy = noise.any();
  const std::uint64_t seed = noise.seed.value_or(0);
  Measurement m;
  for (Eigen::Index i = 0; i < 2; ++i) {
    m.q[i] = quantize(q[i], sensor.resolution[i]);
    if (noisy && noise.q[i] > 0.0) {
      m.q[i] += noise.q[i] * standard_normal(seed, k, static_cast<unsigned>(i));
    }
  }
  Eigen::Vector2d v;
  if (sensor.velocity == VelocityEstimate::kDifference && k > 0) {
    v = (m.q - state.q_m) / control_period;
  } else {
    v = dq;
    if (sensor.velocity == VelocityEstimate::kExact && noisy) {
      for (Eigen::Index i = 0; i < 2; ++i) {
        if (noise.dq[i] > 0.0) {
          v[i] += noise.dq[i] * standard_normal(seed, k, 2 + static_cast<unsigned>(i));
        }
      }
    }
  }
  m.dq = k > 0 && sensor.velocity_cutoff ? Eigen::Vector2d(state.dq_m + alpha * (v - state.dq_m))
                                         : v;
  state.q_m = m.q;
  state.dq_m = m.dq;
  return m;
}

}  // namespace smcsim
