#include "jobs/bounds_cache.hpp"

#include <gtest/gtest.h>

#include "smcsim/errors.hpp"

namespace smcsim::server {
namespace {

void expect_same(const Bounds& a, const Bounds& b) {
  EXPECT_EQ(a.m_plus, b.m_plus);
  EXPECT_EQ(a.m_minus, b.m_minus);
  EXPECT_EQ(a.n_plus, b.n_plus);
  EXPECT_EQ(a.a_plus, b.a_plus);
  EXPECT_EQ(a.v_plus, b.v_plus);
  EXPECT_EQ(a.xi, b.xi);
  EXPECT_EQ(a.tau0_min, b.tau0_min);
}

TEST(BoundsCache, GivesExactlyWhatComputeBoundsGivesAndReusesIt) {
  BoundsCache cache;
  const ArmModel arm;
  const Trajectory circle = Circle{};
  expect_same(cache.get(arm, circle), compute_bounds(arm, circle));
  EXPECT_EQ(cache.hits(), 0u);
  expect_same(cache.get(arm, circle), compute_bounds(arm, circle));
  EXPECT_EQ(cache.hits(), 1u);
}

TEST(BoundsCache, AnyDifferenceInArmTrajectoryOrXiIsAnotherEntry) {
  BoundsCache cache;
  const ArmModel arm;
  ArmModel heavier = arm;
  heavier.m2 = 1.5;
  const Trajectory slow = Circle{.period = 6.0};
  const Trajectory up = Circle{.elbow = Elbow::kUp};
  const Trajectory line = Line{};
  cache.get(arm, Circle{});
  expect_same(cache.get(heavier, Circle{}), compute_bounds(heavier, Circle{}));
  expect_same(cache.get(arm, slow), compute_bounds(arm, slow));
  expect_same(cache.get(arm, up), compute_bounds(arm, up));
  expect_same(cache.get(arm, line), compute_bounds(arm, line));
  expect_same(cache.get(arm, Circle{}, 2.0), compute_bounds(arm, Circle{}, 2.0));
  EXPECT_EQ(cache.hits(), 0u);
}

TEST(BoundsCache, InvalidInputStillThrows) {
  BoundsCache cache;
  EXPECT_THROW(cache.get(ArmModel{}, Circle{{3.0, 3.0}, 0.5, 5.0, Elbow::kDown}), InputError);
  EXPECT_THROW(cache.get(ArmModel{}, Circle{{3.0, 3.0}, 0.5, 5.0, Elbow::kDown}), InputError);
}

}  // namespace
}  // namespace smcsim::server
