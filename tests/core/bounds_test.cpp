#include "smcsim/bounds.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Eigenvalues>

#include "smcsim/errors.hpp"

namespace smcsim {
namespace {

TEST(Bounds, MassEigenvaluesMatchTheClosedForm) {
  // Independent closed form: λ = tr/2 ± sqrt(tr²/4 - det), det M = l1² l2² m2 (m1 + m2 sin² q2).
  const ArmModel arm{4.0, 1.5, 0.9, 0.6, Eigen::Vector2d::Zero()};
  for (double q2 = -3.0; q2 <= 3.0; q2 += 0.25) {
    const Eigen::Matrix2d m = mass_matrix(arm, Eigen::Vector2d(0.0, q2));
    const double s = std::sin(q2);
    const double det = arm.l1 * arm.l1 * arm.l2 * arm.l2 * arm.m2 * (arm.m1 + arm.m2 * s * s);
    const double half_trace = 0.5 * m.trace();
    const double root = std::sqrt(half_trace * half_trace - det);
    const MassEigenvalues e = mass_eigenvalues(arm, q2);
    EXPECT_NEAR(e.max, half_trace + root, 1e-12);
    EXPECT_NEAR(e.min, half_trace - root, 1e-12);
  }
}

TEST(Bounds, MPlusAndMMinusAreTheExtremesOverAllConfigurations) {
  // Dense sweep of q2 with Eigen's solver as the reference; the sweep includes 0 and π.
  for (const ArmModel& arm : {ArmModel{}, ArmModel{2.0, 3.0, 0.7, 1.3, Eigen::Vector2d::Zero()}}) {
    double lo = INFINITY, hi = 0.0;
    for (int i = 0; i <= 3600; ++i) {
      const double q2 = M_PI * i / 3600.0;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(
          mass_matrix(arm, Eigen::Vector2d(0.0, q2)));
      lo = std::min(lo, eig.eigenvalues()[0]);
      hi = std::max(hi, eig.eigenvalues()[1]);
    }
    const Bounds b = compute_bounds(arm, Circle{{0.8, 0.9}, 0.3, 4.0, Elbow::kDown});
    EXPECT_NEAR(b.m_plus, hi, 1e-12);
    EXPECT_NEAR(b.m_minus, lo, 1e-12);
  }
}

TEST(Bounds, PaperValuesAreNotThePrintedOnes) {
  // The paper prints M+ = 204.511 (≈ the square of the true 14.30) and M- = 0.957.
  const Bounds b = compute_bounds(ArmModel{}, Circle{});
  EXPECT_NEAR(b.m_plus, 7.5 + std::sqrt(46.25), 1e-12);  // q2 = 0: M = [[14, 2], [2, 1]]
  EXPECT_NEAR(b.m_minus, 7.5 - std::sqrt(46.25), 1e-12);
  EXPECT_NEAR(b.m_plus * b.m_plus, 204.511, 1e-3);
  EXPECT_NEAR(b.tau0_min, b.m_plus * (b.n_plus / b.m_minus + b.a_plus), 1e-12);
  // The sufficient value is well above the 50 N·m that tracks in simulation.
  EXPECT_GT(b.tau0_min, 100.0);
}

TEST(Bounds, TrajectoryMaximaMatchAnIndependentSweep) {
  const ArmModel arm{};
  const Trajectory path = Circle{};
  const Bounds b = compute_bounds(arm, path, 2.5);
  double n_plus = 0.0, a_plus = 0.0;
  for (int i = 0; i <= 1000; ++i) {
    const DesiredState d = desired_state(arm, path, 5.0 * i / 1000.0);
    n_plus = std::max(n_plus, bias(arm, d.q, d.dq).norm());
    a_plus = std::max(a_plus, d.ddq.norm());
  }
  // The coarser sweep can only miss a peak, by at most O((Δt)²) relative near a smooth maximum.
  EXPECT_GE(b.n_plus, n_plus);
  EXPECT_LT(b.n_plus, n_plus * 1.001);
  EXPECT_GE(b.a_plus, a_plus);
  EXPECT_LT(b.a_plus, a_plus * 1.001);
  EXPECT_EQ(b.xi, 2.5);
  EXPECT_NEAR(b.tau0_min, b.m_plus * (b.n_plus / b.m_minus + b.a_plus) + 2.5, 1e-12);
}

TEST(Bounds, RejectsAnUnreachablePathAndANegativeMargin) {
  EXPECT_THROW(compute_bounds(ArmModel{}, Circle{{1.0, 1.0}, 1.0, 5.0, Elbow::kDown}), InputError);
  EXPECT_THROW(compute_bounds(ArmModel{}, Circle{}, -1.0), InputError);
}

}  // namespace
}  // namespace smcsim
