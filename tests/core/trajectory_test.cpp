#include "smcsim/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "smcsim/errors.hpp"

namespace smcsim {
namespace {

const ArmModel kArm{10.0, 1.0, 1.2, 0.9, Eigen::Vector2d::Zero()};

TEST(Trajectory, CycloidalProgressStartsAndEndsAtRest) {
  const PathProgress start = cycloidal_progress(0.0, 5.0);
  const PathProgress mid = cycloidal_progress(2.5, 5.0);
  const PathProgress end = cycloidal_progress(5.0, 5.0);
  EXPECT_EQ(start.value, 0.0);
  EXPECT_EQ(start.rate, 0.0);
  EXPECT_NEAR(mid.value, 0.5, 1e-15);
  EXPECT_NEAR(mid.rate, 2.0 / 5.0, 1e-15);  // (1 - cos π) / T: peak rate
  EXPECT_EQ(end.value, 1.0);
  EXPECT_EQ(end.rate, 0.0);
  EXPECT_EQ(cycloidal_progress(7.0, 5.0).value, 1.0);  // holds after T
}

TEST(Trajectory, CycloidalDerivativesMatchCentralDifferences) {
  constexpr double kDelta = 1e-6;
  for (double t = 0.1; t < 4.95; t += 0.37) {
    const PathProgress p = cycloidal_progress(t, 5.0);
    const PathProgress a = cycloidal_progress(t + kDelta, 5.0);
    const PathProgress b = cycloidal_progress(t - kDelta, 5.0);
    EXPECT_NEAR(p.rate, (a.value - b.value) / (2 * kDelta), 1e-9);
    EXPECT_NEAR(p.accel, (a.rate - b.rate) / (2 * kDelta), 1e-8);
  }
}

TEST(Trajectory, CycloidalAngleIsTwoPiTimesTheProgressWithItsDerivatives) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  constexpr double kDelta = 1e-6;
  for (double t = -0.5; t < 5.5; t += 0.37) {
    const PathProgress psi = cycloidal_angle(t, 5.0);
    const PathProgress sigma = cycloidal_progress(t, 5.0);
    // Two roundings on values up to 2π.
    EXPECT_NEAR(psi.value, kTwoPi * sigma.value, 4e-15) << t;
    EXPECT_NEAR(psi.rate, kTwoPi * sigma.rate, 4e-15) << t;
    EXPECT_NEAR(psi.accel, kTwoPi * sigma.accel, 4e-15) << t;
    if (t > 0.0 && t < 5.0) {
      const PathProgress a = cycloidal_angle(t + kDelta, 5.0);
      const PathProgress b = cycloidal_angle(t - kDelta, 5.0);
      EXPECT_NEAR(psi.rate, (a.value - b.value) / (2 * kDelta), 1e-8);
      EXPECT_NEAR(psi.accel, (a.rate - b.rate) / (2 * kDelta), 1e-7);
    }
  }
  EXPECT_EQ(cycloidal_angle(5.0, 5.0).value, kTwoPi);
}

TEST(Trajectory, PaperCircleStartsAtTheRightmostPointAndTurnsClockwise) {
  const Trajectory circle = Circle{};
  Eigen::Vector2d x, dx, ddx;
  cartesian_target(circle, 0.0, x, dx, ddx);
  EXPECT_NEAR((x - Eigen::Vector2d(1.5, 1.0)).norm(), 0.0, 1e-15);
  cartesian_target(circle, 1.25, x, dx, ddx);
  EXPECT_LT(x[1], 1.0);  // y_d = y0 - r sin Ψ: the first half turn goes below the centre
  cartesian_target(circle, 5.0, x, dx, ddx);
  EXPECT_NEAR((x - Eigen::Vector2d(1.5, 1.0)).norm(), 0.0, 1e-12);
  EXPECT_EQ(dx.norm(), 0.0);
}

class TrajectoryDerivatives : public ::testing::TestWithParam<Trajectory> {};

TEST_P(TrajectoryDerivatives, JointRatesMatchCentralDifferencesOfInverseKinematics) {
  // q_d' and q_d'' come from J⁻¹; check them against differences of IK and of q_d'.
  constexpr double kDelta = 1e-6;
  const Trajectory& path = GetParam();
  const double period = motion_time(path);
  for (int i = 1; i < 20; ++i) {
    const double t = period * i / 20.0;
    const DesiredState d = desired_state(kArm, path, t);
    const DesiredState a = desired_state(kArm, path, t + kDelta);
    const DesiredState b = desired_state(kArm, path, t - kDelta);
    EXPECT_LT((d.dq - (a.q - b.q) / (2 * kDelta)).norm(), 1e-7) << "t = " << t;
    EXPECT_LT((d.ddq - (a.dq - b.dq) / (2 * kDelta)).norm(), 1e-6) << "t = " << t;
    EXPECT_LT((d.dx - (a.x - b.x) / (2 * kDelta)).norm(), 1e-8) << "t = " << t;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Paths, TrajectoryDerivatives,
    ::testing::Values(Trajectory{Circle{}}, Trajectory{Circle{{0.9, -0.6}, 0.4, 3.0, Elbow::kUp}},
                      Trajectory{Line{{1.6, 0.2}, {0.4, 1.3}, 2.0, Elbow::kDown}}),
    [](const ::testing::TestParamInfo<Trajectory>& param) {
      return std::string(param.index == 0   ? "PaperCircle"
                         : param.index == 1 ? "ElbowUpCircle"
                                            : "Line");
    });

TEST(Trajectory, ElbowUpAndDownReachTheSamePoint) {
  const Trajectory down = Circle{};
  const Trajectory up = Circle{{1.0, 1.0}, 0.5, 5.0, Elbow::kUp};
  const DesiredState a = desired_state(kArm, down, 1.0);
  const DesiredState b = desired_state(kArm, up, 1.0);
  EXPECT_GT(a.q[1], 0.0);
  EXPECT_LT(b.q[1], 0.0);
  EXPECT_LT((forward_kinematics(kArm, a.q) - forward_kinematics(kArm, b.q)).norm(), 1e-12);
}

TEST(Trajectory, LineMovesStraightFromStartToEnd) {
  const Line line{{1.5, 0.5}, {0.5, 1.5}, 2.0, Elbow::kDown};
  const Trajectory path = line;
  Eigen::Vector2d x, dx, ddx;
  cartesian_target(path, 0.7, x, dx, ddx);
  const Eigen::Vector2d u = (line.end - line.start).normalized();
  const Eigen::Vector2d rel = x - line.start;
  EXPECT_NEAR(rel.x() * u.y() - rel.y() * u.x(), 0.0, 1e-15);  // on the segment's line
  cartesian_target(path, 2.0, x, dx, ddx);
  EXPECT_LT((x - line.end).norm(), 1e-15);
}

TEST(Trajectory, CheckReachableAcceptsThePaperCircle) {
  EXPECT_NO_THROW(check_reachable(ArmModel{}, Circle{}));
}

TEST(Trajectory, CheckReachableRejectsACircleCrossingTheOuterEdgeWithTimeAndPoint) {
  const Trajectory too_far = Circle{{1.0, 1.0}, 0.9, 5.0, Elbow::kDown};  // reaches 2.31 > 2
  try {
    check_reachable(ArmModel{}, too_far);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/trajectory");
    EXPECT_NE(std::string(e.what()).find("t = "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("point ("), std::string::npos) << e.what();
  }
}

TEST(Trajectory, CheckReachableRejectsAPathThroughTheBase) {
  // l1 = l2: the base is a singular point (|C| = 1); the line passes through it at t = T/2.
  const Trajectory through_base = Line{{0.5, 0.5}, {-0.5, -0.5}, 2.0, Elbow::kDown};
  EXPECT_THROW(check_reachable(ArmModel{}, through_base), InputError);
}

TEST(Trajectory, CheckReachableRejectsAPathWithinTheMarginOfTheEdge) {
  // Outer radius 1.995 m: reachable (< 2 m) but inside the 1 % margin, where J is near-singular.
  const Trajectory grazing = Circle{{1.0, 1.0}, 1.995 - std::sqrt(2.0), 5.0, Elbow::kDown};
  EXPECT_THROW(check_reachable(ArmModel{}, grazing), InputError);
}

TEST(Trajectory, CheckReachableAgreesWithDenseSamplingOfRandomPaths) {
  // The check decides from closed-form extremes; an independent dense sampling of the path must
  // give the same verdict. Paths whose sampled extreme lies within 1e-6 m of a limit are skipped:
  // there 5e4 samples cannot resolve it (between samples Ψ moves <= 4π/5e4, so the radius error
  // of a circle is below r (2.5e-4)²/8 ~ 1e-8 m).
  const ArmModel model{.l1 = 1.2, .l2 = 0.7};
  const double margin = kReachMarginFraction * (model.l1 + model.l2);
  const double r_min = std::abs(model.l1 - model.l2) + margin;
  const double r_max = model.l1 + model.l2 - margin;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coord(-2.0, 2.0), radius(0.05, 1.5);
  int accepted = 0, rejected = 0;
  for (int n = 0; n < 80; ++n) {
    const Trajectory path =
        n % 2 == 0 ? Trajectory{Circle{{coord(rng), coord(rng)}, radius(rng), 3.0}}
                   : Trajectory{Line{{coord(rng), coord(rng)}, {coord(rng), coord(rng)}, 3.0}};
    double lo = 1e9, hi = 0.0;
    Eigen::Vector2d x, dx, ddx;
    for (int k = 0; k <= 50000; ++k) {
      cartesian_target(path, 3.0 * k / 50000, x, dx, ddx);
      lo = std::min(lo, x.norm());
      hi = std::max(hi, x.norm());
    }
    if (std::abs(lo - r_min) < 1e-6 || std::abs(hi - r_max) < 1e-6) continue;
    const bool sampled_ok = lo >= r_min && hi <= r_max;
    bool checked_ok = true;
    try {
      check_reachable(model, path);
    } catch (const InputError&) {
      checked_ok = false;
    }
    EXPECT_EQ(checked_ok, sampled_ok)
        << "path " << n << ": sampled radii [" << lo << ", " << hi << "]";
    (checked_ok ? accepted : rejected)++;
  }
  EXPECT_GT(accepted, 5);  // both verdicts were exercised
  EXPECT_GT(rejected, 5);
}

TEST(Trajectory, CheckReachableCatchesAViolationBetweenSamples) {
  // A line whose closest approach to the base (l1 = l2: the base is singular) lasts far less than
  // one sampling interval: the closed-form check still rejects it, naming that instant.
  // Margin 0.02 m; the line passes 0.01999999 m from the base, inside the margin over 4e-5 m
  // of its length, while samples are 2e-4 m apart there.
  const Trajectory fast = Line{{-1.0, 0.01999999}, {1.0001, 0.01999999}, 1e4, Elbow::kDown};
  try {
    check_reachable(ArmModel{}, fast);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    const auto at = what.find("t = ");
    ASSERT_NE(at, std::string::npos) << what;
    EXPECT_NEAR(std::stod(what.substr(at + 4)), 5000.0, 1.0) << what;  // closest approach
  }
}

TEST(Trajectory, ValidateNamesTheField) {
  try {
    validate(Trajectory{Circle{{1.0, 1.0}, -0.5, 5.0, Elbow::kDown}});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/trajectory/radius");
  }
  try {
    validate(Trajectory{Line{{1.0, 1.0}, {1.0, NAN}, 5.0, Elbow::kDown}});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/trajectory/end/1");
  }
}

}  // namespace
}  // namespace smcsim
