#include "smcsim/metrics.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <vector>

namespace smcsim {
namespace {

Trace three_samples() {
  // t = 0, 0.5, 1; joint errors (0.1, 0), (0, -0.2), (0, 0); tip errors 0.3, 0, 0.4 m.
  std::array<std::vector<double>, kChannelCount> columns;
  const auto set = [&](Channel c, std::vector<double> v) {
    columns[static_cast<std::size_t>(c)] = std::move(v);
  };
  set(Channel::kT, {0.0, 0.5, 1.0});
  set(Channel::kQ1, {0.9, 1.0, 1.0});
  set(Channel::kQ2, {2.0, 2.2, 2.0});
  set(Channel::kQd1, {1.0, 1.0, 1.0});
  set(Channel::kQd2, {2.0, 2.0, 2.0});
  set(Channel::kDq1, {0, 0, 0});
  set(Channel::kDq2, {0, 0, 0});
  set(Channel::kDqd1, {0, 0, 0});
  set(Channel::kDqd2, {0, 0, 0});
  set(Channel::kS1, {3.0, 0.06, 0.0});
  set(Channel::kS2, {4.0, 0.08, 0.0});  // ||s|| = 5, 0.1, 0
  set(Channel::kTau1, {10.0, -10.0, 0.0});
  set(Channel::kTau2, {0.0, 5.0, 5.0});
  set(Channel::kX, {1.0, 1.0, 1.0});
  set(Channel::kY, {0.0, 0.0, 0.0});
  set(Channel::kXd, {1.3, 1.0, 1.0});
  set(Channel::kYd, {0.0, 0.0, 0.4});
  return Trace::from_columns(columns);
}

TEST(Metrics, HandComputedValues) {
  const Metrics m = compute_metrics(three_samples(), 0.1);
  EXPECT_NEAR(m.rms_joint_error, std::sqrt((0.01 + 0.04) / 3.0), 1e-12);
  EXPECT_NEAR(m.max_joint_error, 0.2, 1e-12);
  EXPECT_NEAR(m.rms_ee_error, std::sqrt((0.09 + 0.16) / 3.0), 1e-12);
  EXPECT_NEAR(m.max_ee_error, 0.4, 1e-12);
  EXPECT_NEAR(m.final_ee_error, 0.4, 1e-12);
  ASSERT_TRUE(m.reaching_time.has_value());
  EXPECT_EQ(*m.reaching_time, 0.5);  // ||s|| = 0.1 <= 0.1 first at t = 0.5
  EXPECT_EQ(m.max_abs_tau, 10.0);
  // Held torques over [0, 0.5) and [0.5, 1): (100 + 0) 0.5 + (100 + 25) 0.5.
  EXPECT_NEAR(m.control_energy, 112.5, 1e-12);
  // |Δtau|: (20 + 5) + (10 + 0) = 35 over 1 s.
  EXPECT_NEAR(m.torque_variation, 35.0, 1e-12);
}

TEST(Metrics, NoReachingTimeWhenTheThresholdIsNeverMet) {
  EXPECT_FALSE(compute_metrics(three_samples(), -1.0).reaching_time.has_value());
}

TEST(Metrics, EmptyTraceGivesZeros) {
  const Metrics m = compute_metrics(Trace{}, 0.1);
  EXPECT_EQ(m.rms_ee_error, 0.0);
  EXPECT_FALSE(m.reaching_time.has_value());
}

}  // namespace
}  // namespace smcsim
