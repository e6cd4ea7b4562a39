#include "smcsim/arm.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "smcsim/errors.hpp"
#include "smcsim/integrator.hpp"
#include "test_util.hpp"

namespace smcsim {
namespace {

// A deliberately asymmetric arm: l1 = l2 and m1 >> m2 hide sign and index mistakes.
const ArmModel kArm{3.0, 1.7, 0.8, 0.55, Eigen::Vector2d(0.0, 0.0)};

TEST(Arm, MassMatrixIsSymmetricPositiveDefinite) {
  testing::StateSampler sampler(1);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Matrix2d m = mass_matrix(kArm, sampler.angles());
    EXPECT_EQ(m(0, 1), m(1, 0));
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(m);
    EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  }
}

TEST(Arm, MassMatrixMatchesThePaperAtTheStretchedPose) {
  // Table 1 arm at q2 = 0: m22 = 1, m12 = 2, m11 = 11 + 4 - 1 = 14 (paper Table 2 upper bounds).
  const Eigen::Matrix2d m = mass_matrix(ArmModel{}, Eigen::Vector2d(0.3, 0.0));
  EXPECT_DOUBLE_EQ(m(0, 0), 14.0);
  EXPECT_DOUBLE_EQ(m(0, 1), 2.0);
  EXPECT_DOUBLE_EQ(m(1, 1), 1.0);
}

TEST(Arm, MassMatrixDotMinusTwiceCoriolisIsSkewSymmetric) {
  // Ṁ by a central difference along dq: exact for the cos q2 term up to O(δ²) ≈ 1e-12.
  testing::StateSampler sampler(2);
  constexpr double kDelta = 1e-6;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d q = sampler.angles();
    const Eigen::Vector2d dq = sampler.speeds();
    const Eigen::Matrix2d m_dot =
        (mass_matrix(kArm, q + kDelta * dq) - mass_matrix(kArm, q - kDelta * dq)) / (2 * kDelta);
    const Eigen::Matrix2d s = m_dot - 2.0 * coriolis_matrix(kArm, q, dq);
    EXPECT_NEAR((s + s.transpose()).norm(), 0.0, 1e-8);
  }
}

TEST(Arm, BiasIsCoriolisTimesVelocity) {
  testing::StateSampler sampler(3);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector2d q = sampler.angles();
    const Eigen::Vector2d dq = sampler.speeds();
    EXPECT_LT((bias(kArm, q, dq) - coriolis_matrix(kArm, q, dq) * dq).norm(), 1e-12);
  }
}

TEST(Arm, BiasMatchesEulerLagrange) {
  // Independent derivation: N_i = Σ_jk (∂m_ij/∂q_k - ½ ∂m_jk/∂q_i) dq_j dq_k (Christoffel form
  // of d/dt ∂L/∂dq - ∂L/∂q), with ∂M/∂q2 by central differences.
  testing::StateSampler sampler(4);
  constexpr double kDelta = 1e-6;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector2d q = sampler.angles();
    const Eigen::Vector2d dq = sampler.speeds();
    const Eigen::Vector2d e2(0.0, kDelta);
    const Eigen::Matrix2d dm_dq2 =
        (mass_matrix(kArm, q + e2) - mass_matrix(kArm, q - e2)) / (2 * kDelta);
    // ∂M/∂q1 = 0, so only k = 2 contributes to the first term and i = 2 to the second.
    const Eigen::Vector2d expected =
        dm_dq2 * dq * dq[1] - Eigen::Vector2d(0.0, 0.5 * dq.dot(dm_dq2 * dq));
    EXPECT_LT((bias(kArm, q, dq) - expected).norm(), 1e-7);
  }
}

TEST(Arm, ForwardDynamicsSolvesTheEquationOfMotion) {
  ArmModel arm = kArm;
  arm.friction = {0.4, 0.15};
  testing::StateSampler sampler(5);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector2d q = sampler.angles();
    const Eigen::Vector2d dq = sampler.speeds();
    const Eigen::Vector2d tau = 10.0 * sampler.speeds();
    const Eigen::Vector2d ddq = forward_dynamics(arm, q, dq, tau);
    const Eigen::Vector2d lhs =
        mass_matrix(arm, q) * ddq + bias(arm, q, dq) + arm.friction.cwiseProduct(dq);
    EXPECT_LT((lhs - tau).norm(), 1e-10 * (1.0 + tau.norm()));
  }
}

TEST(Arm, KineticEnergyIsConservedWithoutTorqueOrFriction) {
  // RK4 at h = 0.25 ms has a local energy error ~ h⁵ |d⁵E|, far below the 1e-9 budget over 10 s
  // (40 000 steps); a sign error in N or a wrong M breaks conservation by orders of magnitude.
  using State = Eigen::Matrix<double, 4, 1>;
  const auto rhs = [](double, const State& x) -> State {
    State dx;
    dx << x.tail<2>(), forward_dynamics(kArm, x.head<2>(), x.tail<2>(), Eigen::Vector2d::Zero());
    return dx;
  };
  State x;
  x << 0.3, 1.1, 1.5, -2.0;
  const double e0 = kinetic_energy(kArm, x.head<2>(), x.tail<2>());
  constexpr double kStep = 2.5e-4;
  for (int k = 0; k < 40000; ++k) x = rk4_step(rhs, k * kStep, x, kStep);
  const double e1 = kinetic_energy(kArm, x.head<2>(), x.tail<2>());
  EXPECT_LT(std::abs(e1 - e0) / e0, 1e-9);
}

TEST(Arm, FrictionDissipatesEnergy) {
  ArmModel arm = kArm;
  arm.friction = {0.5, 0.5};
  const Eigen::Vector2d q(0.2, 0.9), dq(1.0, -1.0);
  // dE/dt = dqᵀ(tau - F dq) with tau = 0: power = -dqᵀ F dq < 0.
  const Eigen::Vector2d ddq = forward_dynamics(arm, q, dq, Eigen::Vector2d::Zero());
  const double power = dq.dot(mass_matrix(arm, q) * ddq) + dq.dot(bias(arm, q, dq));
  EXPECT_NEAR(power, -dq.dot(arm.friction.cwiseProduct(dq)), 1e-10);
}

TEST(Arm, PayloadAddsToTheTipMassOnly) {
  const ArmModel plant = with_payload(kArm, 0.5);
  EXPECT_DOUBLE_EQ(plant.m2, kArm.m2 + 0.5);
  EXPECT_DOUBLE_EQ(plant.m1, kArm.m1);
  EXPECT_DOUBLE_EQ(plant.l1, kArm.l1);
}

TEST(Arm, ValidateNamesTheField) {
  ArmModel arm;
  arm.m2 = 0.0;
  try {
    arm.validate();
    FAIL() << "m2 = 0 accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/robot/m2");
  }
  arm = ArmModel{};
  arm.friction[1] = -1.0;
  try {
    arm.validate();
    FAIL() << "negative friction accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/robot/friction/1");
  }
  arm = ArmModel{};
  arm.l1 = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(arm.validate(), InputError);
  EXPECT_NO_THROW(ArmModel{}.validate());
}

}  // namespace
}  // namespace smcsim
