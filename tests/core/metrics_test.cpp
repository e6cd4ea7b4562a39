#include "smcsim/metrics.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <numbers>
#include <vector>

namespace smcsim {
namespace {

Trace three_samples() {
  // t = 0, 0.5, 1; joint errors (0.1, 0), (0, -0.2), (0, 0); tip errors 0.3, 0, 0.4 m.
  std::array<std::vector<double>, kIdealChannelCount> columns;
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
  const Metrics m = compute_metrics(three_samples(), {.reach_threshold = 0.1});
  EXPECT_NEAR(m.rms_joint_error, std::sqrt((0.01 + 0.04) / 3.0), 1e-12);
  EXPECT_NEAR(m.max_joint_error, 0.2, 1e-12);
  EXPECT_NEAR(m.rms_ee_error, std::sqrt((0.09 + 0.16) / 3.0), 1e-12);
  EXPECT_NEAR(m.max_ee_error, 0.4, 1e-12);
  EXPECT_NEAR(m.final_ee_error, 0.4, 1e-12);
  ASSERT_TRUE(m.reaching_time.has_value());
  EXPECT_EQ(*m.reaching_time, 0.5);  // ||s|| = 0.1 <= 0.1 from t = 0.5 to the end
  ASSERT_TRUE(m.first_reach_time.has_value());
  EXPECT_EQ(*m.first_reach_time, 0.5);
  EXPECT_DOUBLE_EQ(m.on_manifold_fraction, 2.0 / 3.0);  // two of the three samples
  EXPECT_EQ(m.max_abs_tau, 10.0);
  // Held torques over [0, 0.5) and [0.5, 1): (100 + 0) 0.5 + (100 + 25) 0.5.
  EXPECT_NEAR(m.control_energy, 112.5, 1e-12);
  // |Δtau|: (20 + 5) + (10 + 0) = 35 over 1 s.
  EXPECT_NEAR(m.torque_variation, 35.0, 1e-12);
  // ||Δtau||² = 425, 100 over steps of 0.5 s: sqrt((1700 + 400) / 2).
  EXPECT_NEAR(m.rms_torque_rate, std::sqrt(1050.0), 1e-12);
  EXPECT_EQ(m.switching_rate, 0.0);  // s1, s2 go from positive to zero: no sign change
}

TEST(Metrics, NoReachingTimeWhenTheThresholdIsNeverMet) {
  const Metrics m = compute_metrics(three_samples(), {.reach_threshold = -1.0});
  EXPECT_FALSE(m.reaching_time.has_value());
  EXPECT_FALSE(m.first_reach_time.has_value());
  EXPECT_EQ(m.on_manifold_fraction, 0.0);
}

// Samples 0.5 s apart with s = (norms[k], 0): ||s|| is norms[k].
Trace sliding_norms(const std::vector<double>& norms) {
  std::array<std::vector<double>, kIdealChannelCount> columns;
  for (auto& c : columns) c.assign(norms.size(), 0.0);
  for (std::size_t k = 0; k < norms.size(); ++k) {
    columns[static_cast<std::size_t>(Channel::kT)][k] = 0.5 * static_cast<double>(k);
    columns[static_cast<std::size_t>(Channel::kS1)][k] = norms[k];
  }
  return Trace::from_columns(columns);
}

TEST(Metrics, ReachingTimeIsWhenSStaysWithinTheThresholdToTheEnd) {
  // In at t = 0.5, out at t = 1 and 1.5, in again from t = 2 on: reached for good at t = 2.
  const Metrics m = compute_metrics(sliding_norms({5.0, 0.05, 0.3, 0.2, 0.1, 0.0, 0.09}),
                                    {.reach_threshold = 0.1});
  ASSERT_TRUE(m.reaching_time.has_value());
  EXPECT_EQ(*m.reaching_time, 2.0);
  ASSERT_TRUE(m.first_reach_time.has_value());
  EXPECT_EQ(*m.first_reach_time, 0.5);
  EXPECT_DOUBLE_EQ(m.on_manifold_fraction, 4.0 / 7.0);
}

TEST(Metrics, ARunThatStartsOnTheManifoldAndLeavesItHasNoReachingTime) {
  // On the manifold at t = 0 (s = 0, the default start), lost after: first reached at 0, never
  // settled (the paper's tau0 = 20 behaves so, Simulator.PaperScenarioFailsToTrackWithTau0Of20).
  const Metrics m = compute_metrics(sliding_norms({0.0, 0.02, 0.5, 3.0, 8.0}), {});
  EXPECT_FALSE(m.reaching_time.has_value());
  ASSERT_TRUE(m.first_reach_time.has_value());
  EXPECT_EQ(*m.first_reach_time, 0.0);
  EXPECT_DOUBLE_EQ(m.on_manifold_fraction, 2.0 / 5.0);
}

TEST(Metrics, ARunOnTheManifoldThroughoutReachesItAtTheStart) {
  const Metrics m = compute_metrics(sliding_norms({0.0, 0.1, 0.0}), {.reach_threshold = 0.1});
  ASSERT_TRUE(m.reaching_time.has_value());
  EXPECT_EQ(*m.reaching_time, 0.0);
  EXPECT_EQ(m.on_manifold_fraction, 1.0);
  // One sample: reached at its time when within the threshold, else not at all.
  const Metrics one = compute_metrics(sliding_norms({0.2}), {.reach_threshold = 0.1});
  EXPECT_FALSE(one.reaching_time.has_value());
  EXPECT_FALSE(one.first_reach_time.has_value());
  EXPECT_EQ(one.on_manifold_fraction, 0.0);
}

TEST(Metrics, EmptyTraceGivesZeros) {
  const Metrics m = compute_metrics(Trace{}, {});
  EXPECT_EQ(m.rms_ee_error, 0.0);
  EXPECT_FALSE(m.reaching_time.has_value());
  EXPECT_FALSE(m.first_reach_time.has_value());
  EXPECT_EQ(m.on_manifold_fraction, 0.0);
  EXPECT_EQ(m.chattering_power, 0.0);
  EXPECT_FALSE(m.chattering_frequency.has_value());
}

// n samples spaced dt: the torques and sliding variables given per sample, every other channel 0.
using Signal = std::function<double(std::size_t k)>;
Trace signals(std::size_t n, double dt, const Signal& tau1, const Signal& tau2,
              const Signal& s1 = {}, const Signal& s2 = {}) {
  std::array<std::vector<double>, kIdealChannelCount> columns;
  for (auto& c : columns) c.assign(n, 0.0);
  const auto fill = [&](Channel c, const Signal& f) {
    for (std::size_t k = 0; k < n; ++k) {
      columns[static_cast<std::size_t>(c)][k] = f ? f(k) : 0.0;
    }
  };
  fill(Channel::kT, [dt](std::size_t k) { return static_cast<double>(k) * dt; });
  fill(Channel::kTau1, tau1);
  fill(Channel::kTau2, tau2);
  fill(Channel::kS1, s1);
  fill(Channel::kS2, s2);
  return Trace::from_columns(columns);
}

Signal sine(double amplitude, double hz, double dt, double phase = 0.0) {
  return [=](std::size_t k) {
    return amplitude * std::sin(2.0 * std::numbers::pi * hz * static_cast<double>(k) * dt + phase);
  };
}
Signal zero() {
  return [](std::size_t) { return 0.0; };
}

TEST(Metrics, SineAboveTheCutoffIsAllChatteringAtItsFrequency) {
  // 5001 samples at 1 ms, padded to 5120: bins of Δf = 1 / 5.12 s = 0.195 Hz. None of these
  // frequencies is on a bin (0.2 to 0.4 Δf off), and tau2 has another phase and amplitude.
  constexpr double dt = 1e-3;
  constexpr std::size_t n = 5001;
  ASSERT_EQ(spectrum_length(n), 5120u);
  const double bin = 1.0 / (5120 * dt);
  for (const double hz : {37.3, 123.4, 250.05, 432.1}) {
    const Metrics m =
        compute_metrics(signals(n, dt, sine(3.0, hz, dt, 0.3), sine(1.0, hz, dt, 2.0)), {});
    // The rectangular record leaks of order 1 / (π² (f - fc) T) below fc: at most 4e-4 here.
    EXPECT_NEAR(m.chattering_power, 1.0, 1e-3) << hz;
    ASSERT_TRUE(m.chattering_frequency.has_value()) << hz;
    // The log-parabola refinement: within 0.3 bin for any padding (at most 0.27 bin measured);
    // the largest bin alone is only within 0.5 bin.
    EXPECT_NEAR(*m.chattering_frequency, hz, 0.3 * bin) << hz;
  }
}

TEST(Metrics, SineBelowTheCutoffHasNoChatteringPowerNorFrequency) {
  // 4096 samples need no padding, and 20 / (4096 dt) = 4.88 Hz is on a bin: no leakage at all,
  // the power above fc = 10 Hz is FFT round-off (about 1e-30 of the total).
  constexpr double dt = 1e-3;
  const double hz = 20.0 / (4096 * dt);
  const Metrics m = compute_metrics(signals(4096, dt, sine(3.0, hz, dt), sine(1.0, hz, dt)), {});
  EXPECT_LT(m.chattering_power, 1e-12);
  EXPECT_FALSE(m.chattering_frequency.has_value());
  // Off a bin and padded, a 2 Hz sine over 5 s leaks a little, at most 1 / (π² fc T) = 0.2 %.
  const Metrics padded = compute_metrics(signals(5001, dt, sine(3.0, 2.0, dt), zero()), {});
  EXPECT_LT(padded.chattering_power, 1.0 / (std::numbers::pi * std::numbers::pi * 10.0 * 5.0));
}

TEST(Metrics, TwoSinesSplitThePowerAsTheirAmplitudesSquared) {
  // On bins and unpadded (4096 samples), so no leakage: the fraction is exact to round-off.
  constexpr double dt = 1e-3;
  constexpr double bin = 1.0 / (4096 * dt);
  const double a1 = 3.0, a2 = 1.0;  // at 20 bins = 4.88 Hz and 400 bins = 97.7 Hz
  const Signal mix = [&](std::size_t k) {
    return sine(a1, 20 * bin, dt)(k) + sine(a2, 400 * bin, dt, 1.0)(k);
  };
  const Metrics m = compute_metrics(signals(4096, dt, mix, zero()), {});
  EXPECT_NEAR(m.chattering_power, a2 * a2 / (a1 * a1 + a2 * a2), 1e-12);
  ASSERT_TRUE(m.chattering_frequency.has_value());
  EXPECT_NEAR(*m.chattering_frequency, 400 * bin, 0.3 * bin);
  // The cutoff is a parameter: at 100 Hz nothing is left above it.
  const Metrics above = compute_metrics(signals(4096, dt, mix, zero()), {.chattering_cutoff = 100});
  EXPECT_LT(above.chattering_power, 1e-12);
  EXPECT_FALSE(above.chattering_frequency.has_value());
}

TEST(Metrics, ConstantTorqueCountsInTheTotalPower) {
  // DC is in the denominator: a C offset under a sine of amplitude A leaves (A²/2) / (C² + A²/2).
  constexpr double dt = 1e-3;
  constexpr double bin = 1.0 / (4096 * dt);
  const double c = 2.0, a = 1.0;
  const Signal offset = [&](std::size_t k) { return c + sine(a, 300 * bin, dt)(k); };
  const Metrics m = compute_metrics(signals(4096, dt, offset, zero()), {});
  EXPECT_NEAR(m.chattering_power, 0.5 * a * a / (c * c + 0.5 * a * a), 1e-12);
}

TEST(Metrics, SquareWaveAtTheSamplingRate) {
  // tau = ±(A, -B), alternating every sample: each step changes tau by 2 (A, B), so
  // rms_torque_rate = 2 sqrt(A² + B²) / Ts, and all the power is at the Nyquist bin 1 / (2 Ts).
  constexpr double ts = 2e-3;
  constexpr std::size_t n = 1024;
  const double a = 50.0, b = 20.0;
  const auto alternating = [](double v) {
    return [v](std::size_t k) { return k % 2 == 0 ? v : -v; };
  };
  // s1 alternates: n - 1 changes. s2 = +, 0, -, 0, +, ...: n / 2 non-zero samples, each of
  // another sign than the last non-zero one, so n / 2 - 1 changes.
  const Signal s2 = [](std::size_t k) { return k % 4 == 0 ? 1.0 : k % 4 == 2 ? -1.0 : 0.0; };
  const Metrics m =
      compute_metrics(signals(n, ts, alternating(a), alternating(-b), alternating(0.5), s2), {});
  const double span = static_cast<double>(n - 1) * ts;
  EXPECT_NEAR(m.rms_torque_rate, 2.0 * std::sqrt(a * a + b * b) / ts, 1e-9);
  EXPECT_NEAR(m.torque_variation, 2.0 * (a + b) / ts, 1e-9);
  EXPECT_DOUBLE_EQ(m.switching_rate, static_cast<double>((n - 1) + (n / 2 - 1)) / span);
  EXPECT_NEAR(m.chattering_power, 1.0, 1e-12);
  ASSERT_TRUE(m.chattering_frequency.has_value());
  EXPECT_DOUBLE_EQ(*m.chattering_frequency, 1.0 / (2.0 * ts));
}

TEST(Metrics, SignChangesSkipExactZeros) {
  // +, 0, -, 0, 0, - , + : two changes; the zeros in between count as nothing.
  const std::vector<double> s = {1.0, 0.0, -2.0, 0.0, 0.0, -1.0, 3.0};
  const Metrics m = compute_metrics(
      signals(
          s.size(), 0.5, zero(), zero(), [&](std::size_t k) { return s[k]; }, zero()),
      {});
  EXPECT_DOUBLE_EQ(m.switching_rate, 2.0 / 3.0);  // over t_last - t_0 = 3 s
}

TEST(Metrics, ZeroTorqueAndSingleSamplesHaveNoChattering) {
  const Metrics still = compute_metrics(signals(5001, 1e-3, zero(), zero()), {});
  EXPECT_EQ(still.chattering_power, 0.0);
  EXPECT_FALSE(still.chattering_frequency.has_value());
  EXPECT_EQ(still.rms_torque_rate, 0.0);
  EXPECT_EQ(still.switching_rate, 0.0);
  const Trace one = signals(1, 1e-3, sine(1.0, 1.0, 1e-3, 1.0), zero(), sine(1.0, 1.0, 1e-3, 1.0));
  const Metrics single = compute_metrics(one, {});
  EXPECT_EQ(single.chattering_power, 0.0);
  EXPECT_FALSE(single.chattering_frequency.has_value());
  EXPECT_EQ(single.rms_torque_rate, 0.0);
  EXPECT_EQ(single.switching_rate, 0.0);
  EXPECT_EQ(torque_spectrum(one).size(), 0u);
}

TEST(Metrics, TorqueSpectrumIntegratesToTheMeanSquareTorque) {
  // Parseval with the one-sided weights, through the zero padding (5001 -> 5120 samples).
  constexpr double dt = 1e-3;
  constexpr std::size_t n = 5001;
  const Signal wobble = [](std::size_t k) {
    const double x = static_cast<double>(k);
    return 3.0 + std::sin(0.001 * x * x) + (k % 7 == 0 ? 5.0 : -1.0);
  };
  const Signal other = sine(2.0, 123.0, dt);
  const TorqueSpectrum spectrum = torque_spectrum(signals(n, dt, wobble, other));
  ASSERT_EQ(spectrum.size(), 5120u / 2 + 1);
  EXPECT_DOUBLE_EQ(spectrum.bin_width, 1.0 / (5120 * dt));
  EXPECT_DOUBLE_EQ(spectrum.frequency(spectrum.size() - 1), 1.0 / (2.0 * dt));
  for (const auto& [psd, f] :
       {std::pair{&spectrum.psd1, wobble}, std::pair{&spectrum.psd2, other}}) {
    double integral = 0.0, mean_square = 0.0;
    for (const double p : *psd) integral += p * spectrum.bin_width;
    for (std::size_t k = 0; k < n; ++k) mean_square += f(k) * f(k) / static_cast<double>(n);
    EXPECT_NEAR(integral, mean_square, 1e-12 * mean_square);
  }
}

TEST(Metrics, SpectrumLengthIsTheNextMultipleOfFourWithPrimeFactorsUpToFive) {
  const auto smooth = [](std::size_t m) {
    for (const std::size_t p : {2u, 3u, 5u}) {
      while (m % p == 0) m /= p;
    }
    return m == 1;
  };
  for (std::size_t n = 0; n <= 3000; ++n) {
    std::size_t expected = 4;
    while (expected < n || !smooth(expected)) expected += 4;
    ASSERT_EQ(spectrum_length(n), expected) << n;
  }
  EXPECT_EQ(spectrum_length(5001), 5120u);
  EXPECT_EQ(spectrum_length(4096), 4096u);
  EXPECT_EQ(spectrum_length(1'000'000), 1'000'000u);  // 2^6 5^6
}

}  // namespace
}  // namespace smcsim
