#include "smcsim/trig.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

namespace smcsim {
namespace {

// Error of `value` in units in the last place of the exact result, taken from long double
// sinl/cosl (64-bit mantissa: 11 bits more than the double under test).
double ulps(double value, long double exact) {
  const double rounded = static_cast<double>(exact);
  const double ulp = std::nextafter(std::abs(rounded), std::numeric_limits<double>::infinity()) -
                     std::abs(rounded);
  return static_cast<double>(std::abs(static_cast<long double>(value) - exact)) / ulp;
}

struct Accuracy {
  double max_ulps;
  double max_abs;
};

Accuracy measure(double limit, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> x_of(-limit, limit);
  Accuracy a{0.0, 0.0};
  for (int i = 0; i < 200'000; ++i) {
    const double x = x_of(rng);
    const SinCos sc = sin_cos(x);
    const long double s = sinl(x), c = cosl(x);
    a.max_ulps = std::max({a.max_ulps, ulps(sc.sin, s), ulps(sc.cos, c)});
    a.max_abs = std::max({a.max_abs, static_cast<double>(std::abs(sc.sin - s)),
                          static_cast<double>(std::abs(sc.cos - c))});
  }
  return a;
}

// The bounds the header states. Measured (2,000,000 points a range): 0.75 ulp on [-π/4, π/4]
// (the polynomials alone), 1.42 ulp to |x| = 4, 1.46 to 100, 2.27 to 2^20 (the rounding of
// the reduced argument grows with n); glibc's own sin/cos are within 0.52 ulp.
TEST(SinCos, WithinOneUlpOnThePolynomialsInterval) {
  EXPECT_LT(measure(std::numbers::pi / 4.0, 1).max_ulps, 1.0);
}

TEST(SinCos, WithinOneAndAHalfUlpForJointAngles) {
  EXPECT_LT(measure(4.0, 2).max_ulps, 1.5);
  EXPECT_LT(measure(100.0, 3).max_ulps, 1.5);
}

TEST(SinCos, WithinTwoAndAHalfUlpOverTheWholeKernelRange) {
  const Accuracy a = measure(kSinCosKernelLimit, 4);
  EXPECT_LT(a.max_ulps, 2.5);
  EXPECT_LT(a.max_abs, 2.3e-16);  // 1 ulp of 1: never worse than libm by more than that
}

TEST(SinCos, AbsoluteErrorStaysTinyNextToTheZerosAtMultiplesOfHalfPi) {
  // Next to k π/2 the result is tiny and its relative error large: the reduced argument
  // carries an absolute error of about 1e-19 (measured 1.1e-19 for k up to 600,000).
  double worst = 0.0;
  for (int k = 1; k < 600'000; k += 7) {
    double x = static_cast<double>(k * 1.5707963267948966192313216916397514L);
    for (int step = 0; step < 3; ++step, x = std::nextafter(x, 1e300)) {
      const SinCos sc = sin_cos(x);
      worst = std::max({worst, static_cast<double>(std::abs(sc.sin - sinl(x))),
                        static_cast<double>(std::abs(sc.cos - cosl(x)))});
    }
  }
  EXPECT_LT(worst, 1e-18);
}

TEST(SinCos, EachQuadrantHasItsSigns) {
  for (int quadrant = -8; quadrant < 8; ++quadrant) {
    const double x = (quadrant + 0.5) * std::numbers::pi / 2.0;  // the middle of the quadrant
    const SinCos sc = sin_cos(x);
    EXPECT_EQ(std::signbit(sc.sin), std::signbit(std::sin(x))) << x;
    EXPECT_EQ(std::signbit(sc.cos), std::signbit(std::cos(x))) << x;
    EXPECT_NEAR(sc.sin * sc.sin + sc.cos * sc.cos, 1.0, 4.5e-16) << x;
  }
}

TEST(SinCos, ZeroIsExact) {
  EXPECT_EQ(sin_cos(0.0).sin, 0.0);
  EXPECT_EQ(sin_cos(0.0).cos, 1.0);
  EXPECT_TRUE(std::signbit(sin_cos(-0.0).sin));
}

TEST(SinCos, BeyondTheKernelRangeAndForNonFiniteArgumentsItIsLibm) {
  for (const double x : {kSinCosKernelLimit * 1.5, -3e7, 1e300}) {
    EXPECT_EQ(sin_cos(x).sin, std::sin(x));
    EXPECT_EQ(sin_cos(x).cos, std::cos(x));
  }
  EXPECT_TRUE(std::isnan(sin_cos(std::numeric_limits<double>::quiet_NaN()).sin));
  EXPECT_TRUE(std::isnan(sin_cos(std::numeric_limits<double>::infinity()).cos));
}

}  // namespace
}  // namespace smcsim
