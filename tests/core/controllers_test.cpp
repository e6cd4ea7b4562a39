#include "smcsim/controllers.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "smcsim/errors.hpp"
#include "test_util.hpp"

namespace smcsim {
namespace {

const ArmModel kArm{};

DesiredState desired_at(const Eigen::Vector2d& q, const Eigen::Vector2d& dq) {
  DesiredState d;
  d.x = d.dx = d.ddx = Eigen::Vector2d::Zero();
  d.q = q;
  d.dq = dq;
  d.ddq = Eigen::Vector2d(0.3, -0.2);
  return d;
}

TEST(Controllers, SlidingVariableIsCQePlusDqe) {
  const Controller law = UnitVector{{2.0, 5.0}, 10.0, 0.0};
  ControllerState state;
  const DesiredState d = desired_at({1.0, 1.0}, {0.5, 0.0});
  const ControlOutput u = control(law, kArm, state, {0.9, 1.2}, {0.4, 0.1}, d, 1e-3);
  EXPECT_NEAR(u.s[0], 2.0 * 0.1 + 0.1, 1e-15);
  EXPECT_NEAR(u.s[1], 5.0 * -0.2 - 0.1, 1e-15);
}

TEST(Controllers, IdealUnitLawHasNormTau0WheneverSIsNonZero) {
  const Controller law = UnitVector{{10.0, 10.0}, 50.0, 0.0};
  ControllerState state;
  testing::StateSampler sampler(11);
  for (int i = 0; i < 500; ++i) {
    const DesiredState d = desired_at(sampler.angles(), sampler.speeds());
    // Errors over many decades, down to ||s|| ~ 1e-12, where the law is still a unit vector.
    const double scale = std::pow(10.0, -12.0 + 12.0 * i / 500.0);
    const ControlOutput u = control(law, kArm, state, d.q + scale * sampler.speeds(),
                                    d.dq + scale * sampler.speeds(), d, 1e-3);
    ASSERT_GT(u.s.norm(), 0.0);
    EXPECT_NEAR(u.tau.norm(), 50.0, 50.0 * 4e-16 * 4);  // a few ulps of tau0
    EXPECT_GT(u.tau.dot(u.s), 0.0);                     // along s
  }
}

TEST(Controllers, UnitLawIsZeroOnTheManifold) {
  const Controller law = UnitVector{};
  ControllerState state;
  const DesiredState d = desired_at({0.5, 1.0}, {0.1, 0.2});
  EXPECT_EQ(control(law, kArm, state, d.q, d.dq, d, 1e-3).tau, Eigen::Vector2d::Zero());
}

TEST(Controllers, BoundaryLayerIsLinearInsideAndUnitOutside) {
  const Controller law = UnitVector{{10.0, 10.0}, 50.0, 0.2};
  ControllerState state;
  const DesiredState d = desired_at({0.5, 1.0}, {0.0, 0.0});
  const ControlOutput inside =
      control(law, kArm, state, d.q, {-0.06, 0.08}, d, 1e-3);  // ||s|| = 0.1
  EXPECT_NEAR(inside.tau.norm(), 50.0 * 0.1 / 0.2, 1e-12);
  const ControlOutput outside = control(law, kArm, state, d.q, {-0.6, 0.8}, d, 1e-3);  // ||s|| = 1
  EXPECT_NEAR(outside.tau.norm(), 50.0, 1e-12);
}

TEST(Controllers, ComponentwiseLawSwitchesEachJointOnItsOwn) {
  const Controller sign_law = Componentwise{{10.0, 10.0}, {30.0, 7.0}, {0.0, 0.0}};
  ControllerState state;
  const DesiredState d = desired_at({0.5, 1.0}, {0.0, 0.0});
  const ControlOutput u = control(sign_law, kArm, state, d.q, {-1e-9, 2.0}, d, 1e-3);
  EXPECT_EQ(u.tau, Eigen::Vector2d(30.0, -7.0));
  const Controller sat_law = Componentwise{{10.0, 10.0}, {30.0, 7.0}, {0.5, 0.5}};
  const ControlOutput v = control(sat_law, kArm, state, d.q, {-0.25, 2.0}, d, 1e-3);
  EXPECT_NEAR(v.tau[0], 15.0, 1e-12);  // s1 = 0.25 = φ/2
  EXPECT_EQ(v.tau[1], -7.0);
}

TEST(Controllers, SuperTwistingIntegratesTheSignOfS) {
  const Controller law = SuperTwisting{{10.0, 10.0}, {4.0, 2.0}, {100.0, 10.0}};
  ControllerState state;
  const DesiredState d = desired_at({0.5, 1.0}, {0.0, 0.0});
  // s = (0.25, -0.04): tau = k1 sqrt|s| sign(s) + v, with v = 0 at the first instant.
  const ControlOutput u0 = control(law, kArm, state, d.q, {-0.25, 0.04}, d, 0.01);
  EXPECT_NEAR(u0.tau[0], 4.0 * 0.5, 1e-12);
  EXPECT_NEAR(u0.tau[1], -2.0 * 0.2, 1e-12);
  EXPECT_NEAR(state.v[0], 1.0, 1e-12);   // 0.01 s × 100 × sign(+)
  EXPECT_NEAR(state.v[1], -0.1, 1e-12);  // 0.01 s × 10 × sign(-)
  const ControlOutput u1 = control(law, kArm, state, d.q, {-0.25, 0.04}, d, 0.01);
  EXPECT_NEAR(u1.tau[0], 2.0 + 1.0, 1e-12);
}

TEST(Controllers, ComputedTorqueCancelsTheNominalDynamics) {
  // With q = q_d and dq = dq_d, tau = M q_d'' + N + F dq: exactly the inverse dynamics.
  ArmModel arm = kArm;
  arm.friction = {0.3, 0.1};
  const Controller law = ComputedTorque{};
  ControllerState state;
  const DesiredState d = desired_at({0.5, 1.0}, {0.7, -0.4});
  const ControlOutput u = control(law, arm, state, d.q, d.dq, d, 1e-3);
  const Eigen::Vector2d ddq = forward_dynamics(arm, d.q, d.dq, u.tau);
  EXPECT_LT((ddq - d.ddq).norm(), 1e-12);
  EXPECT_LT((sliding_gains(law) - Eigen::Vector2d(5.0, 5.0)).norm(), 1e-15);
}

TEST(Controllers, TorqueLimitSaturatesEachJoint) {
  const Eigen::Vector2d tau(30.0, -40.0);
  EXPECT_EQ(apply_torque_limit(tau, std::nullopt), tau);
  EXPECT_EQ(apply_torque_limit(tau, Eigen::Vector2d(20.0, 50.0)), Eigen::Vector2d(20.0, -40.0));
}

TEST(Controllers, ValidateNamesTheField) {
  const auto path_of = [](const Controller& c) -> std::string {
    try {
      validate(c);
    } catch (const InputError& e) {
      return e.path();
    }
    return "";
  };
  EXPECT_EQ(path_of(UnitVector{{10.0, 0.0}, 50.0, 0.0}), "/controller/c/1");
  EXPECT_EQ(path_of(UnitVector{{10.0, 10.0}, -1.0, 0.0}), "/controller/tau0");
  EXPECT_EQ(path_of(UnitVector{{10.0, 10.0}, 1.0, -0.1}), "/controller/boundary_layer");
  EXPECT_EQ(path_of(Componentwise{{1.0, 1.0}, {1.0, 1.0}, {0.0, -1.0}}),
            "/controller/boundary_layer/1");
  EXPECT_EQ(path_of(SuperTwisting{{1.0, 1.0}, {1.0, INFINITY}, {1.0, 1.0}}), "/controller/k1/1");
  EXPECT_EQ(path_of(ComputedTorque{{1.0, 1.0}, {0.0, 1.0}}), "/controller/kd/0");
  EXPECT_EQ(path_of(UnitVector{}), "");
}

}  // namespace
}  // namespace smcsim
