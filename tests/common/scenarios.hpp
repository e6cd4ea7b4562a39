#pragma once
// Scenarios several suites exercise the core with, built in one place.
#include "smcsim/simulator.hpp"

namespace smcsim::testing {

/// The line trajectory with every plant-side option on: a 0.5 kg payload, a constant plus
/// 2 Hz sine disturbance, for `law`.
inline Scenario disturbed_line(const Controller& law) {
  Scenario s;
  s.controller = law;
  s.trajectory = Line{};
  s.payload = 0.5;
  s.disturbance.constant = Eigen::Vector2d(2.0, -1.0);
  s.disturbance.amplitude = Eigen::Vector2d(1.0, 1.0);
  s.disturbance.frequency = 2.0;
  return s;
}

/// Computed torque with gains far too high for Ts = 10 ms: diverges within the run
/// (Simulator.DivergenceEndsTheRun...).
inline Scenario diverging_scenario() {
  Scenario s;
  s.controller = ComputedTorque{{1e6, 1e6}, {1e4, 1e4}};
  s.simulation.control_period = 0.01;
  return s;
}

}  // namespace smcsim::testing
