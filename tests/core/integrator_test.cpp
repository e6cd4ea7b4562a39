#include "smcsim/integrator.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Core>

namespace smcsim {
namespace {

double error_after_one_second(int steps) {
  // Harmonic oscillator x'' = -x from (1, 0): exact solution (cos t, -sin t).
  using State = Eigen::Vector2d;
  const auto rhs = [](double, const State& x) -> State { return {x[1], -x[0]}; };
  State x(1.0, 0.0);
  const double h = 1.0 / steps;
  for (int k = 0; k < steps; ++k) x = rk4_step(rhs, k * h, x, h);
  return (x - State(std::cos(1.0), -std::sin(1.0))).norm();
}

TEST(Integrator, Rk4IsFourthOrder) {
  // Halving h divides the global error by 2⁴ = 16; allow 15..17 for the higher-order terms.
  const double coarse = error_after_one_second(20);
  const double fine = error_after_one_second(40);
  EXPECT_GT(coarse / fine, 15.0);
  EXPECT_LT(coarse / fine, 17.0);
}

TEST(Integrator, Rk4UsesTheTimeArgument) {
  // x' = cos t from 0: x(π/2) = 1. An integrator that ignored t would give π/2.
  using State = Eigen::Matrix<double, 1, 1>;
  const auto rhs = [](double t, const State&) -> State { return State(std::cos(t)); };
  State x(0.0);
  constexpr int kSteps = 100;
  const double h = (M_PI / 2) / kSteps;
  for (int k = 0; k < kSteps; ++k) x = rk4_step(rhs, k * h, x, h);
  EXPECT_NEAR(x[0], 1.0, 1e-9);
}

}  // namespace
}  // namespace smcsim
