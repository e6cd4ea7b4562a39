#pragma once

#include <random>
#include <string>

#include <Eigen/Core>

#include "smcsim/errors.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim::testing {

/// Seeded random joint states for property tests: angles in [-π, π], speeds in [-3, 3] rad/s.
class StateSampler {
 public:
  explicit StateSampler(unsigned seed) : rng_(seed) {}
  Eigen::Vector2d angles() { return {angle_(rng_), angle_(rng_)}; }
  Eigen::Vector2d speeds() { return {speed_(rng_), speed_(rng_)}; }

 private:
  std::mt19937 rng_;
  std::uniform_real_distribution<double> angle_{-3.14159, 3.14159};
  std::uniform_real_distribution<double> speed_{-3.0, 3.0};
};

/// The JSON Pointer that Scenario::validate() names, or "" when the scenario is valid.
inline std::string input_error_path(const Scenario& s) {
  try {
    s.validate();
  } catch (const InputError& e) {
    return e.path();
  }
  return "";
}

}  // namespace smcsim::testing
