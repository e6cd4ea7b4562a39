#pragma once

#include <cmath>
#include <cstdint>

namespace smcsim {

/// sin x and cos x of one angle.
struct SinCos {
  double sin = 0.0;
  double cos = 1.0;
};

/// |x| (rad) up to which sin_cos uses its own inline kernel; beyond it (and for NaN or ±inf)
/// it returns std::sin and std::cos. 2^20 keeps n (π/2) exact in the range reduction below.
inline constexpr double kSinCosKernelLimit = 1048576.0;

/// sin x and cos x together, inline. Accuracy against long double references
/// (tests/core/trig_test.cpp): within 1 ulp for |x| <= π/4, 1.5 ulp for |x| <= 100 and 2.5 ulp
/// up to kSinCosKernelLimit; next to the zeros at multiples of π/2, where an ulp of the result
/// is tiny, the absolute error stays below 1e-18. (glibc: 0.52 ulp.)
///
/// Why not libm: every control period needs several (the desired path, its tip, the plant's
/// elbow), and glibc's out-of-line sincos was 42 % of the paper scenario. This is fdlibm's algorithm
/// (Sun, 1993; glibc's and musl's k_sin.c and k_cos.c): x = n π/2 + r by Cody-Waite reduction
/// with π/2 in three parts (the first two of 33 significant bits, so that n times them is
/// exact for |n| < 2^20), minimax polynomials in r on [-π/4, π/4], then the quadrant n mod 4.
/// The polynomials are evaluated by Estrin's scheme (powers of r² in parallel) for a shorter
/// dependency chain. Pure arithmetic: the same result on every platform (without FMA
/// contraction), where libm's differ between versions.
inline SinCos sin_cos(double x) {
  if (!(std::abs(x) <= kSinCosKernelLimit)) return {std::sin(x), std::cos(x)};
  // Below 2^-27, sin x rounds to x and cos x to 1 (and sin(-0) stays -0).
  if (std::abs(x) < 0x1p-27) return {x, 1.0};
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2Hi = 1.57079632673412561417e+00;   // first 33 bits of π/2
  constexpr double kPio2Mid = 6.07710050630396597660e-11;  // next 33 bits
  constexpr double kPio2Lo = 2.02226624871116645580e-21;   // π/2 - kPio2Hi - kPio2Mid, rounded
  // Adding and removing 1.5·2^52 rounds to the nearest integer in the default rounding mode
  // without needing SSE4.1's roundsd (the portable x86-64 baseline has none).
  constexpr double kRoundShift = 6755399441055744.0;
  const double fn = (x * kTwoOverPi + kRoundShift) - kRoundShift;
  const auto n = static_cast<std::int64_t>(fn);
  // x - fn·kPio2Hi is exact (Sterbenz), both products with the 33-bit parts are exact.
  const double r = ((x - fn * kPio2Hi) - fn * kPio2Mid) - fn * kPio2Lo;

  const double z = r * r;
  const double z2 = z * z;
  const double z4 = z2 * z2;
  // fdlibm __kernel_sin: sin r = r + r³ (S1 + z S2 + ... + z⁵ S6), error < 2^-58.
  constexpr double kS1 = -1.66666666666666324348e-01, kS2 = 8.33333333332248946124e-03,
                   kS3 = -1.98412698298579493134e-04, kS4 = 2.75573137070700676789e-06,
                   kS5 = -2.50507602534068634195e-08, kS6 = 1.58969099521155010221e-10;
  const double sin_tail = (kS2 + z * kS3) + z2 * (kS4 + z * kS5) + z4 * kS6;
  const double s = r + (r * z) * (kS1 + z * sin_tail);
  // fdlibm __kernel_cos: cos r = 1 - z/2 + z² (C1 + z C2 + ... + z⁵ C6), with 1 - z/2 split
  // so that its rounding error is recovered, error < 2^-58.
  constexpr double kC1 = 4.16666666666666019037e-02, kC2 = -1.38888888888741095749e-03,
                   kC3 = 2.48015872894767294178e-05, kC4 = -2.75573143513906633035e-07,
                   kC5 = 2.08757232129817482790e-09, kC6 = -1.13596475577881948265e-11;
  const double cos_poly = (kC1 + z * kC2) + z2 * (kC3 + z * kC4) + z4 * (kC5 + z * kC6);
  const double hz = 0.5 * z;
  const double w = 1.0 - hz;
  const double c = w + (((1.0 - w) - hz) + z2 * cos_poly);

  // Quadrant n mod 4: (s, c), (c, -s), (-s, -c), (-c, s).
  const double sin_abs = (n & 1) != 0 ? c : s;
  const double cos_abs = (n & 1) != 0 ? s : c;
  return {(n & 2) != 0 ? -sin_abs : sin_abs, ((n + 1) & 2) != 0 ? -cos_abs : cos_abs};
}

}  // namespace smcsim
