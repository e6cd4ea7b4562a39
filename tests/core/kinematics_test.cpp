#include "smcsim/kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/LU>  // determinant(): without it a Release build finds no definition

#include "smcsim/errors.hpp"
#include "test_util.hpp"

namespace smcsim {
namespace {

// l1 ≠ l2: with l1 = l2 = 1 the paper's typo 2 l1² l2² in C equals the right 2 l1 l2.
const ArmModel kArm{10.0, 1.0, 1.2, 0.7, Eigen::Vector2d::Zero()};

TEST(Kinematics, InverseThenForwardReturnsThePointForBothElbows) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> radius(0.55, 1.85);  // inside [0.5, 1.9] less a margin
  std::uniform_real_distribution<double> angle(-3.1, 3.1);
  for (int i = 0; i < 500; ++i) {
    const double r = radius(rng);
    const double a = angle(rng);
    const Eigen::Vector2d p(r * std::cos(a), r * std::sin(a));
    for (const Elbow elbow : {Elbow::kDown, Elbow::kUp}) {
      const Eigen::Vector2d q = inverse_kinematics(kArm, p, elbow);
      // Round-off only: a few ulps through atan2, cos and sin on O(1) values.
      EXPECT_LT((forward_kinematics(kArm, q) - p).norm(), 1e-12);
      if (elbow == Elbow::kDown) {
        EXPECT_GE(q[1], 0.0);
      } else {
        EXPECT_LE(q[1], 0.0);
      }
    }
  }
}

TEST(Kinematics, ForwardThenInverseReturnsTheAnglesOnTheirBranch) {
  testing::StateSampler sampler(8);
  for (int i = 0; i < 200; ++i) {
    Eigen::Vector2d q = sampler.angles();
    if (std::abs(std::sin(q[1])) < 0.05) continue;  // too close to singular to compare angles
    const Elbow elbow = q[1] > 0 ? Elbow::kDown : Elbow::kUp;
    const Eigen::Vector2d back = inverse_kinematics(kArm, forward_kinematics(kArm, q), elbow);
    // Compare as angles (modulo 2π).
    EXPECT_NEAR(std::remainder(back[0] - q[0], 2 * M_PI), 0.0, 1e-9);
    EXPECT_NEAR(std::remainder(back[1] - q[1], 2 * M_PI), 0.0, 1e-9);
  }
}

TEST(Kinematics, InverseWithAReferenceIsTheNotesFormulaOnTheNearestBranch) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> radius(0.55, 1.85);
  std::uniform_real_distribution<double> angle(-3.1, 3.1);
  std::uniform_int_distribution<int> turns(-3, 3);
  for (int i = 0; i < 500; ++i) {
    const double a = angle(rng);
    const Eigen::Vector2d p = radius(rng) * Eigen::Vector2d(std::cos(a), std::sin(a));
    for (const Elbow elbow : {Elbow::kDown, Elbow::kUp}) {
      const JointSolution notes = solve_inverse_kinematics(kArm, p, elbow);
      // A reference within 3 rad of a branch 2πk away picks that branch.
      const double branch = notes.q[0] + 2.0 * std::numbers::pi * turns(rng);
      const double reference = branch + angle(rng);
      const JointSolution near = solve_inverse_kinematics(kArm, p, elbow, reference);
      // atan2 of (sin q1, cos q1) against the difference of two atan2: a few ulps of 2π·4.
      EXPECT_NEAR(near.q[0], branch, 1e-14);
      EXPECT_EQ(near.q[1], notes.q[1]);
      EXPECT_EQ(near.angles.c1, notes.angles.c1);
      EXPECT_EQ(near.angles.s12, notes.angles.s12);
    }
  }
}

TEST(Kinematics, JacobianMatchesCentralDifferences) {
  // Central differences: truncation O(δ²) ≈ 1e-10, round-off ε/δ ≈ 1e-11.
  constexpr double kDelta = 1e-5;
  testing::StateSampler sampler(9);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector2d q = sampler.angles();
    Eigen::Matrix2d numeric;
    for (int j = 0; j < 2; ++j) {
      Eigen::Vector2d e = Eigen::Vector2d::Zero();
      e[j] = kDelta;
      numeric.col(j) =
          (forward_kinematics(kArm, q + e) - forward_kinematics(kArm, q - e)) / (2 * kDelta);
    }
    EXPECT_LT((jacobian(kArm, q) - numeric).norm(), 1e-8);
  }
}

TEST(Kinematics, JacobianDotMatchesCentralDifferencesAlongTheMotion) {
  constexpr double kDelta = 1e-5;
  testing::StateSampler sampler(10);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector2d q = sampler.angles();
    const Eigen::Vector2d dq = sampler.speeds();
    const Eigen::Matrix2d numeric =
        (jacobian(kArm, q + kDelta * dq) - jacobian(kArm, q - kDelta * dq)) / (2 * kDelta);
    EXPECT_LT((jacobian_dot(kArm, q, dq) - numeric).norm(), 1e-7);
  }
}

TEST(Kinematics, JacobianDeterminantIsL1L2SinQ2) {
  const Eigen::Vector2d q(0.4, 1.1);
  EXPECT_NEAR(jacobian(kArm, q).determinant(), kArm.l1 * kArm.l2 * std::sin(q[1]), 1e-14);
}

TEST(Kinematics, OutOfReachPointIsATypedError) {
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(2.0, 0.0), Eigen::Vector2d(0.2, 0.1)}) {
    try {
      inverse_kinematics(kArm, p, Elbow::kDown);
      FAIL() << "no error for " << p.transpose();
    } catch (const KinematicsError& e) {
      EXPECT_EQ(e.kind(), KinematicsError::Kind::kUnreachable) << e.what();
    }
  }
}

TEST(Kinematics, SingularPointIsATypedError) {
  // Fully stretched (r = l1 + l2) and fully folded (r = |l1 - l2|).
  for (const double r : {kArm.l1 + kArm.l2, kArm.l1 - kArm.l2}) {
    try {
      inverse_kinematics(kArm, Eigen::Vector2d(0.0, r), Elbow::kUp);
      FAIL() << "no error at r = " << r;
    } catch (const KinematicsError& e) {
      EXPECT_EQ(e.kind(), KinematicsError::Kind::kSingular) << e.what();
    }
  }
}

}  // namespace
}  // namespace smcsim

namespace smcsim {
namespace {

TEST(Kinematics, SolvedLinkAnglesMatchTheTrigonometryOfTheSolvedJoints) {
  // The closed-form sines and cosines must be those of q1 and q1 + q2 to round-off
  // (a few ulps of 1: 1e-14 leaves room for the division by r²).
  const ArmModel arm{.l1 = 1.2, .l2 = 0.7};
  testing::StateSampler sampler(11);
  int checked = 0;
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector2d q = sampler.angles();
    if (std::abs(std::sin(q[1])) < 1e-3) continue;
    const Eigen::Vector2d p = forward_kinematics(arm, q);
    for (const Elbow elbow : {Elbow::kDown, Elbow::kUp}) {
      const JointSolution s = solve_inverse_kinematics(arm, p, elbow);
      const LinkAngles direct = link_angles(s.q);
      EXPECT_NEAR(s.angles.s1, direct.s1, 1e-14);
      EXPECT_NEAR(s.angles.c1, direct.c1, 1e-14);
      EXPECT_NEAR(s.angles.s12, direct.s12, 1e-14);
      EXPECT_NEAR(s.angles.c12, direct.c12, 1e-14);
      ++checked;
    }
  }
  EXPECT_GT(checked, 3000);
}

}  // namespace
}  // namespace smcsim
