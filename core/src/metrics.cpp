#include "smcsim/metrics.hpp"

#include <algorithm>
#include <cmath>

namespace smcsim {

Metrics compute_metrics(const Trace& trace, double reach_threshold) {
  Metrics m;
  const std::size_t n = trace.size();
  if (n == 0) return m;
  const auto t = trace[Channel::kT];
  const auto q1 = trace[Channel::kQ1], q2 = trace[Channel::kQ2];
  const auto qd1 = trace[Channel::kQd1], qd2 = trace[Channel::kQd2];
  const auto x = trace[Channel::kX], y = trace[Channel::kY];
  const auto xd = trace[Channel::kXd], yd = trace[Channel::kYd];
  const auto s1 = trace[Channel::kS1], s2 = trace[Channel::kS2];
  const auto tau1 = trace[Channel::kTau1], tau2 = trace[Channel::kTau2];

  double joint_sq = 0.0;
  double ee_sq = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double e1 = qd1[k] - q1[k];
    const double e2 = qd2[k] - q2[k];
    joint_sq += e1 * e1 + e2 * e2;
    m.max_joint_error = std::max({m.max_joint_error, std::abs(e1), std::abs(e2)});
    // Squares, not std::hypot: the values are bounded (tip within l1 + l2, |dq| below
    // kMaxJointSpeed), so nothing overflows, and hypot was 2 % of the paper scenario.
    const double dx = xd[k] - x[k];
    const double dy = yd[k] - y[k];
    const double ee2 = dx * dx + dy * dy;
    ee_sq += ee2;
    m.max_ee_error = std::max(m.max_ee_error, std::sqrt(ee2));
    if (!m.reaching_time && std::sqrt(s1[k] * s1[k] + s2[k] * s2[k]) <= reach_threshold) {
      m.reaching_time = t[k];
    }
    m.max_abs_tau = std::max({m.max_abs_tau, std::abs(tau1[k]), std::abs(tau2[k])});
    if (k + 1 < n) {
      m.control_energy += (tau1[k] * tau1[k] + tau2[k] * tau2[k]) * (t[k + 1] - t[k]);
      m.torque_variation += std::abs(tau1[k + 1] - tau1[k]) + std::abs(tau2[k + 1] - tau2[k]);
    }
  }
  const double count = static_cast<double>(n);
  m.rms_joint_error = std::sqrt(joint_sq / count);
  m.rms_ee_error = std::sqrt(ee_sq / count);
  m.final_ee_error = std::hypot(xd[n - 1] - x[n - 1], yd[n - 1] - y[n - 1]);
  const double span = t[n - 1] - t[0];
  m.torque_variation = span > 0.0 ? m.torque_variation / span : 0.0;
  return m;
}

}  // namespace smcsim
