// The describing-function prediction: its root against the loop's transfer function evaluated
// independently (complex arithmetic), against the simulator's spectrum for several designs,
// and the cases it does not apply to.
#include "smcsim/chattering.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <string>

#include "smcsim/arm.hpp"
#include "smcsim/metrics.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim {
namespace {

// G(jω) = -(jω + c) e^(-jωD) / (m (jω)² (jωT + 1)), the loop of one joint from tau_c to s
// (s = c q_e + q_e' falls as the torque rises: q_e = q_d - q).
std::complex<double> loop(double w, double c, double d, double t, double m) {
  const std::complex<double> p(0.0, w);
  return -(p + c) * std::exp(-p * d) / (m * p * p * (t * p + 1.0));
}

TEST(Chattering, TheCrossoverIsWhereTheLoopIsMinusOneOverTheRelaysGain) {
  for (const double c : {2.0, 10.0, 40.0}) {
    for (const double t : {0.0, 0.002, 0.01}) {
      for (const double d : {0.0005, 0.0035}) {
        const std::optional<double> w = relay_crossover(c, d, t);
        ASSERT_TRUE(w) << c << " " << t << " " << d;
        // The relay closes the loop as tau_c = +N(a) s (it pushes s towards 0 through G's
        // minus sign): the balance is G(jω) N(a) = 1, G(jω) on the positive real axis.
        const std::complex<double> g = loop(*w, c, d, t, 1.0);
        EXPECT_GT(g.real(), 0.0);
        EXPECT_NEAR(g.imag() / std::abs(g), 0.0, 1e-9) << c << " " << t << " " << d;
      }
    }
  }
}

TEST(Chattering, TheAmplitudesAreTheRelaysFirstHarmonicThroughTheLoop) {
  Scenario s;
  s.controller = Componentwise{{10.0, 20.0}, {100.0, 30.0}, {0.0, 0.0}};
  s.actuator.time_constant = {0.005, 0.002};
  s.actuator.delay_periods = 2;
  const ChatteringPrediction p = predict_chattering(s);
  ASSERT_TRUE(p.any()) << p.reason;
  const Eigen::Matrix2d m = mass_matrix(with_payload(s.robot, s.payload),
                                        desired_state(s.robot, s.trajectory, 0.0).q);
  const double d = 2.5 * s.simulation.control_period;
  for (Eigen::Index j = 0; j < 2; ++j) {
    const JointChattering& x = *p.joints[static_cast<std::size_t>(j)];
    const double w = 2.0 * std::numbers::pi * x.frequency;
    const auto& law = std::get<Componentwise>(s.controller);
    const double t = s.actuator.time_constant[j];
    const double relay = 4.0 * law.tau0[j] / std::numbers::pi;
    // The applied torque: the relay's first harmonic through 1 / (jωT + 1).
    EXPECT_NEAR(x.torque_amplitude, relay / std::abs(std::complex<double>(1.0, w * t)),
                1e-9 * relay);
    // s: the relay's first harmonic through the whole loop.
    EXPECT_NEAR(x.s_amplitude, relay * std::abs(loop(w, law.c[j], d, t, m(j, j))),
                1e-9 * x.s_amplitude);
  }
}

TEST(Chattering, ALoopWhoseLagsOutweighTheSlidingLinesLeadHasNoCrossover) {
  // 1/c = 0.01 s against T + D = 0.0105 s.
  EXPECT_FALSE(relay_crossover(100.0, 0.0005, 0.01));
  EXPECT_TRUE(relay_crossover(90.0, 0.0005, 0.01));
}

// The strongest frequency above 10 Hz of joint j's applied torque, and the first-harmonic
// amplitude of the power within ±20 % of it (the cycle's period wanders by a sample, which
// spreads its line over several bins).
struct Measured {
  double frequency = 0.0;
  double amplitude = 0.0;
};
Measured measured(const Trace& trace, std::size_t j) {
  const TorqueSpectrum s = torque_spectrum(trace);
  const std::vector<double>& psd = j == 0 ? s.psd1 : s.psd2;
  std::size_t peak = 0;
  for (std::size_t i = 0; i < psd.size(); ++i) {
    if (s.frequency(i) > 10.0 && (peak == 0 || psd[i] > psd[peak])) peak = i;
  }
  double power = 0.0;
  for (std::size_t i = 0; i < psd.size(); ++i) {
    if (std::abs(s.frequency(i) - s.frequency(peak)) <= 0.2 * s.frequency(peak)) {
      power += psd[i] * s.bin_width;
    }
  }
  return {s.frequency(peak), std::sqrt(2.0 * power)};  // a sine of amplitude A: A² / 2
}

TEST(Chattering, ThePredictedLimitCycleIsTheSimulatedOneWithinFifteenPercent) {
  struct Design {
    double c;
    double t;
    int d;
  };
  for (const Design& design : {Design{5.0, 0.005, 0}, Design{10.0, 0.002, 1},
                               Design{20.0, 0.01, 3}, Design{40.0, 0.005, 1},
                               Design{10.0, 0.0, 3}}) {
    Scenario s;
    s.controller = Componentwise{{design.c, design.c}, {100.0, 30.0}, {0.0, 0.0}};
    s.actuator.time_constant = {design.t, design.t};
    s.actuator.delay_periods = design.d;
    const Result r = simulate(s);
    ASSERT_EQ(r.outcome, Outcome::kSucceeded);
    const ChatteringPrediction p = predict_chattering(s);
    // The metric itself: the strongest line of tau1 + tau2 above the cutoff, joint 1's (its
    // tau0 is 100 N·m against 30), which the prediction puts where joint 2's is (equal c, T).
    ASSERT_TRUE(p.joints[0]) << p.reason;
    ASSERT_TRUE(r.metrics.chattering_frequency);
    EXPECT_NEAR(*r.metrics.chattering_frequency, p.joints[0]->frequency,
                0.15 * p.joints[0]->frequency)
        << "c = " << design.c << ", T = " << design.t << ", d = " << design.d;
    for (std::size_t j = 0; j < 2; ++j) {
      ASSERT_TRUE(p.joints[j]) << p.reason;
      const Measured m = measured(r.trace, j);
      const std::string what = "c = " + std::to_string(design.c) + ", T = " +
                               std::to_string(design.t) + ", d = " + std::to_string(design.d) +
                               ", joint " + std::to_string(j + 1);
      // The describing function keeps the first harmonic only and treats the hold as a
      // delay of Ts/2; the sampled relay switches on the grid of Ts. 15 %: the bound,
      // measured 1-12 % over 36 designs.
      EXPECT_NEAR(m.frequency, p.joints[j]->frequency, 0.15 * p.joints[j]->frequency) << what;
      EXPECT_NEAR(m.amplitude, p.joints[j]->torque_amplitude,
                  0.15 * p.joints[j]->torque_amplitude)
          << what;
    }
  }
}

TEST(Chattering, WithASensorThePredictionTakesItsFiltersIntoTheLoop) {
  // The velocity by differencing, through a low-pass, with and without an encoder's steps.
  struct Design {
    double c;
    double t;
    int d;
    double cutoff;
    double resolution;
  };
  for (const Design& design :
       {Design{10.0, 0.005, 0, 100.0, 0.0}, Design{5.0, 0.002, 2, 50.0, 0.0},
        Design{20.0, 0.005, 0, 100.0, 2.0 * std::numbers::pi / 65536.0}}) {
    Scenario s;
    s.controller = Componentwise{{design.c, design.c}, {100.0, 30.0}, {0.0, 0.0}};
    s.actuator.time_constant = {design.t, design.t};
    s.actuator.delay_periods = design.d;
    s.sensor.velocity = VelocityEstimate::kDifference;
    s.sensor.velocity_cutoff = design.cutoff;
    s.sensor.resolution = {design.resolution, design.resolution};
    const Result r = simulate(s);
    ASSERT_EQ(r.outcome, Outcome::kSucceeded);
    const ChatteringPrediction p = predict_chattering(s);
    ASSERT_TRUE(p.any()) << p.reason;
    const std::string what = "c = " + std::to_string(design.c) + ", fc = " +
                             std::to_string(design.cutoff) + " Hz";
    for (std::size_t j = 0; j < 2; ++j) {
      ASSERT_TRUE(p.joints[j]) << p.reason;
      // 15 %, as for an exact sensor; measured 1-6 % over 36 such designs.
      EXPECT_NEAR(measured(r.trace, j).frequency, p.joints[j]->frequency,
                  0.15 * p.joints[j]->frequency)
          << what;
    }
    // The exact sensor's prediction, which ignores the filters, lies higher: the filters'
    // phase lag lowers the frequency at which the loop balances.
    Scenario exact = s;
    exact.sensor = Sensor{};
    EXPECT_GT(predict_chattering(exact).joints[0]->frequency, p.joints[0]->frequency) << what;
  }
}

// The velocity estimator's complex gain at ω, measured by running its recursion (the
// sensor's own measure()) on a sampled sine and fitting the output's sine and cosine parts:
// an independent check of the filters the prediction writes in closed form.
std::complex<double> measured_velocity_gain(const Sensor& sensor, double ts, double w) {
  SensorState state;
  const double alpha = filter_gain(sensor, ts);
  double ss = 0.0, sc = 0.0, cc = 0.0, ys = 0.0, yc = 0.0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double t = k * ts;
    const Eigen::Vector2d q(std::sin(w * t), 0.0);
    const Eigen::Vector2d dq(w * std::cos(w * t), 0.0);
    const Measurement m = measure(sensor, alpha, state, k, q, dq, ts);
    if (k < n / 10) continue;  // the filter's transient
    const double s = std::sin(w * t), c = std::cos(w * t);
    ss += s * s;
    sc += s * c;
    cc += c * c;
    ys += m.dq[0] * s;
    yc += m.dq[0] * c;
  }
  // y = A cos + B sin in the least-squares sense. The true velocity is w cos(w t), and a gain
  // F = |F| e^(-jφ) gives y = |F| w cos(w t - φ): A = |F| w cos φ, B = |F| w sin φ, so
  // F = (A - jB) / w.
  const double det = cc * ss - sc * sc;
  const double a = (yc * ss - ys * sc) / det;
  const double b = (ys * cc - yc * sc) / det;
  return std::complex<double>(a, -b) / w;
}

TEST(Chattering, TheSensedBalanceHoldsForTheFiltersAsTheyRun) {
  Scenario s;
  s.controller = Componentwise{{10.0, 20.0}, {100.0, 30.0}, {0.0, 0.0}};
  s.actuator.time_constant = {0.005, 0.002};
  s.actuator.delay_periods = 1;
  s.sensor.velocity = VelocityEstimate::kDifference;
  s.sensor.velocity_cutoff = 80.0;
  const ChatteringPrediction p = predict_chattering(s);
  ASSERT_TRUE(p.any()) << p.reason;
  const double ts = s.simulation.control_period;
  const double d = 1.5 * ts;
  const auto& law = std::get<Componentwise>(s.controller);
  for (Eigen::Index j = 0; j < 2; ++j) {
    const double w = 2.0 * std::numbers::pi * p.joints[static_cast<std::size_t>(j)]->frequency;
    const std::complex<double> f = measured_velocity_gain(s.sensor, ts, w);
    const std::complex<double> zero = law.c[j] + std::complex<double>(0.0, w) * f;
    const double residual = std::arg(zero) - w * d - std::atan(w * s.actuator.time_constant[j]);
    // The fit's error over 180,000 samples is far below 1e-4 rad.
    EXPECT_NEAR(residual, 0.0, 1e-4) << "joint " << j + 1;
  }
}

TEST(Chattering, ASensorAloneLagsTheRelayEnoughForALimitCycle) {
  // An ideal actuator, but the velocity through a difference and a 50 Hz low-pass: the relay
  // is late by the filters, and chatters well below the sampling rate (114 Hz measured).
  Scenario s;
  s.controller = Componentwise{{10.0, 10.0}, {100.0, 30.0}, {0.0, 0.0}};
  s.sensor.velocity = VelocityEstimate::kDifference;
  s.sensor.velocity_cutoff = 50.0;
  const ChatteringPrediction p = predict_chattering(s);
  ASSERT_TRUE(p.any()) << p.reason;
  const Result r = simulate(s);
  ASSERT_EQ(r.outcome, Outcome::kSucceeded);
  for (std::size_t j = 0; j < 2; ++j) {
    ASSERT_TRUE(p.joints[j]);
    EXPECT_LT(p.joints[j]->frequency, 250.0);
    EXPECT_NEAR(measured(r.trace, j).frequency, p.joints[j]->frequency,
                0.15 * p.joints[j]->frequency);
  }
}

TEST(Chattering, ARootJustBelowNyquistIsFound) {
  // Joint 2 without lag or delay, read through a 450 Hz low-pass: it balances within a few Hz
  // of the 500 Hz Nyquist frequency, where a grid stepping past it would find nothing.
  Scenario s;
  s.controller = Componentwise{{10.0, 10.0}, {100.0, 30.0}, {0.0, 0.0}};
  s.actuator.time_constant = {0.005, 0.0};
  s.sensor.velocity_cutoff = 450.0;
  const ChatteringPrediction p = predict_chattering(s);
  ASSERT_TRUE(p.joints[1]) << p.reason;
  EXPECT_GT(p.joints[1]->frequency, 400.0);
  EXPECT_LE(p.joints[1]->frequency, 500.0);
}

TEST(Chattering, TheTorqueLimitSetsTheRelaysLevelAndABindingRateLimitStopsThePrediction) {
  Scenario s;
  s.controller = Componentwise{{10.0, 10.0}, {100.0, 30.0}, {0.0, 0.0}};
  s.actuator.time_constant = {0.005, 0.005};
  const double free = predict_chattering(s).joints[0]->torque_amplitude;
  s.torque_limit = Eigen::Vector2d(20.0, 50.0);
  const ChatteringPrediction limited = predict_chattering(s);
  EXPECT_NEAR(limited.joints[0]->torque_amplitude, free * 20.0 / 100.0, 1e-12 * free);
  EXPECT_NEAR(limited.joints[1]->torque_amplitude,
              predict_chattering(Scenario{s.robot, s.payload, s.trajectory, s.controller,
                                          std::nullopt, s.disturbance, s.actuator, s.sensor,
                                          s.simulation})
                  .joints[1]
                  ->torque_amplitude,
              1e-9)
      << "a limit above tau0 clips nothing";
  const Result r = simulate(s);
  EXPECT_LE(r.metrics.max_abs_tau, 50.0);
  // 2 x 20 N·m through 5 ms is 8,000 N·m/s at a switch: a limit of 1,000 binds.
  s.actuator.rate_limit = Eigen::Vector2d(1000.0, 1e6);
  const ChatteringPrediction bound = predict_chattering(s);
  EXPECT_FALSE(bound.joints[0]);
  EXPECT_TRUE(bound.joints[1]);
  EXPECT_NE(bound.reason.find("rate limit"), std::string::npos) << bound.reason;
}

TEST(Chattering, ThePredictionSaysWhyItDoesNotApply) {
  Scenario s;  // unit vector law
  s.actuator.time_constant = {0.005, 0.005};
  ChatteringPrediction p = predict_chattering(s);
  EXPECT_FALSE(p.any());
  EXPECT_NE(p.reason.find("unit vector"), std::string::npos) << p.reason;

  s.controller = Componentwise{{10.0, 10.0}, {50.0, 50.0}, {0.0, 0.0}};
  s.actuator = Actuator{};
  p = predict_chattering(s);
  EXPECT_FALSE(p.any());
  EXPECT_NE(p.reason.find("ideal actuator"), std::string::npos) << p.reason;

  s.actuator.time_constant = {0.005, 0.005};
  s.controller = Componentwise{{10.0, 200.0}, {50.0, 50.0}, {0.0, 0.0}};
  p = predict_chattering(s);
  EXPECT_TRUE(p.joints[0]);
  EXPECT_FALSE(p.joints[1]) << "1/c = 5 ms <= T + D = 5.5 ms";
  EXPECT_NE(p.reason.find("joint 2"), std::string::npos) << p.reason;

  s.controller = Componentwise{{10.0, 10.0}, {50.0, 50.0}, {0.2, 0.0}};
  p = predict_chattering(s);
  EXPECT_FALSE(p.joints[0]) << "a boundary layer is not a relay";
  EXPECT_TRUE(p.joints[1]);
  EXPECT_NE(p.reason.find("boundary layer"), std::string::npos) << p.reason;
}

}  // namespace
}  // namespace smcsim
