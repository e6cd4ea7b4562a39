#pragma once
// Generated data ranges for the property tests of the axes (ticks_test, chart_test).
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <utility>

namespace smcsim::testing {

inline std::string num_text(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

// Data ranges as plots meet them: tiny and huge magnitudes, negative, straddling zero, spans
// down to 1e-6 of the values, constant (lo == hi) and one sample.
inline std::pair<double, double> random_range(std::mt19937& rng) {
  std::uniform_real_distribution<double> exponent(-12.0, 12.0), unit(-1.0, 1.0), u01(0.0, 1.0);
  const double scale = std::pow(10.0, exponent(rng));
  const double kind = u01(rng);
  if (kind < 0.1) {  // constant, possibly zero
    const double v = kind < 0.02 ? 0.0 : unit(rng) * scale;
    return {v, v};
  }
  if (kind < 0.3) {  // a narrow span around a large value
    const double centre = unit(rng) * scale;
    const double span = std::abs(centre) * std::pow(10.0, -6.0 * u01(rng)) + 1e-300;
    return {centre, centre + span};
  }
  double lo = unit(rng) * scale, hi = unit(rng) * scale;
  if (lo > hi) std::swap(lo, hi);
  return {lo, hi};
}

}  // namespace smcsim::testing
