#pragma once

#include <optional>

#include "smcsim/trace.hpp"

namespace smcsim {

/// Tracking quality of one run, computed over the recorded samples k = 0..n-1.
struct Metrics {
  double rms_joint_error = 0.0;         ///< rad, sqrt(mean_k ||q_d - q||²)
  double max_joint_error = 0.0;         ///< rad, max_k max_i |q_d,i - q_i|
  double rms_ee_error = 0.0;            ///< m, sqrt(mean_k ||x_d - x||²), tip distance
  double max_ee_error = 0.0;            ///< m, max_k ||x_d - x||
  double final_ee_error = 0.0;          ///< m, ||x_d - x|| at the last sample
  std::optional<double> reaching_time;  ///< s, first t_k with ||s|| <= threshold; none if never
  double max_abs_tau = 0.0;             ///< N·m, max over k and i of |tau_i|
  double control_energy = 0.0;          ///< N²·m²·s, Σ_{k<n-1} ||tau_k||² (t_{k+1} - t_k)
  double torque_variation = 0.0;  ///< N·m/s, Σ_k Σ_i |tau_{k+1,i} - tau_{k,i}| / (t_last - t_0)
};

/// Metrics of a trace; `reach_threshold` (rad/s) defines reaching_time. An empty trace gives
/// all zeros and no reaching time. With one sample per control period (record_every = 1)
/// control_energy is exact for the held torque.
Metrics compute_metrics(const Trace& trace, double reach_threshold);

}  // namespace smcsim
