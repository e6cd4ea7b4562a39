#include "smcsim/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstring>
#include <span>
#include <utility>

#include <unsupported/Eigen/FFT>

namespace smcsim {
namespace {

// Power above the cutoff at most this fraction of the total is round-off, not signal: an FFT's
// relative error is about 1e-15 in amplitude, so about 1e-30 in power.
constexpr double kNoPower = 1e-12;

int sign_of(double v) {
  return (v > 0.0) - (v < 0.0);  // 0 for 0 and NaN
}

// Sign changes along x: a sample whose sign differs from the last non-zero sign before it.
// Branch-free: a chattering s changes sign every other sample, which a branch mispredicts.
std::size_t sign_changes(std::span<const double> x) {
  std::size_t changes = 0;
  int last = 0;
  for (const double v : x) {
    const int s = sign_of(v);
    changes += static_cast<std::size_t>(s * last < 0);
    last = s != 0 ? s : last;
  }
  return changes;
}

struct Chattering {
  double power = 0.0;
  std::optional<double> frequency;
};

Chattering chattering(const TorqueSpectrum& spectrum, double cutoff) {
  Chattering out;
  const std::size_t bins = spectrum.size();
  const auto power = [&](std::size_t j) { return spectrum.psd1[j] + spectrum.psd2[j]; };
  double total = 0.0, above = 0.0, peak_power = -1.0;
  std::size_t peak = 0;
  for (std::size_t j = 0; j < bins; ++j) {
    const double p = power(j);
    total += p;
    if (spectrum.frequency(j) > cutoff) {
      above += p;
      if (p > peak_power) {
        peak_power = p;
        peak = j;
      }
    }
  }
  if (!(total > 0.0)) return out;
  out.power = above / total;
  if (!(above > kNoPower * total)) return out;
  // A parabola through the logarithms of the peak and its neighbours; past the Nyquist bin the
  // spectrum of a real signal is its mirror image.
  double f = spectrum.frequency(peak);
  const double b = peak_power;
  const double c = peak + 1 < bins ? power(peak + 1) : power(peak - 1);
  const double a = peak > 0 ? power(peak - 1) : c;
  if (a > 0.0 && c > 0.0 && b >= a && b >= c) {
    const double la = std::log(a), lb = std::log(b), lc = std::log(c);
    const double curvature = la - 2.0 * lb + lc;
    if (curvature < 0.0) {
      const double delta = std::clamp(0.5 * (la - lc) / curvature, -0.5, 0.5);
      const double refined = (static_cast<double>(peak) + delta) * spectrum.bin_width;
      if (refined > cutoff) f = refined;
    }
  }
  out.frequency = f;
  return out;
}

}  // namespace

TorqueSpectrum torque_spectrum(const Trace& trace, TorqueSignal signal);

namespace {

// The chattering measures of one torque (applied or command): torque_variation,
// rms_torque_rate, and the power and frequency above the cutoff. One definition for both.
struct TorqueChattering {
  double variation = 0.0;
  double rms_rate = 0.0;
  Chattering spectral;
};

TorqueChattering torque_chattering(const Trace& trace, TorqueSignal signal,
                                   const MetricOptions& options) {
  TorqueChattering out;
  const std::size_t n = trace.size();
  const bool command = signal == TorqueSignal::kCommand && trace.has(Channel::kTauCmd2);
  const auto t = trace[Channel::kT];
  const auto tau1 = trace[command ? Channel::kTauCmd1 : Channel::kTau1];
  const auto tau2 = trace[command ? Channel::kTauCmd2 : Channel::kTau2];
  double variation = 0.0;
  double rate_sq = 0.0;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double step = t[k + 1] - t[k];
    const double d1 = tau1[k + 1] - tau1[k];
    const double d2 = tau2[k + 1] - tau2[k];
    variation += std::abs(d1) + std::abs(d2);
    rate_sq += (d1 * d1 + d2 * d2) / (step * step);
  }
  const double span = t[n - 1] - t[0];
  if (span > 0.0) {
    out.variation = variation / span;
    out.rms_rate = std::sqrt(rate_sq / (static_cast<double>(n) - 1.0));
  }
  out.spectral = chattering(torque_spectrum(trace, signal), options.chattering_cutoff);
  return out;
}

// Whether the trace's command is its applied torque, bit for bit (no actuator section: a sensor
// alone): its measures are then the same numbers, not computed twice.
bool command_is_applied(const Trace& trace) {
  if (!trace.has(Channel::kTauCmd2)) return true;
  for (const auto& [cmd, applied] : {std::pair{Channel::kTauCmd1, Channel::kTau1},
                                    std::pair{Channel::kTauCmd2, Channel::kTau2}}) {
    const auto a = trace[cmd], b = trace[applied];
    if (std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) != 0) return false;
  }
  return true;
}

}  // namespace

std::size_t spectrum_length(std::size_t n) {
  for (std::size_t m = std::max<std::size_t>(4, (n + 3) / 4 * 4);; m += 4) {
    std::size_t r = m;
    for (const std::size_t p : {2u, 3u, 5u}) {
      while (r % p == 0) r /= p;
    }
    if (r == 1) return m;
  }
}

TorqueSpectrum torque_spectrum(const Trace& trace) {
  return torque_spectrum(trace, TorqueSignal::kApplied);
}

TorqueSpectrum torque_spectrum(const Trace& trace, TorqueSignal signal) {
  const bool command = signal == TorqueSignal::kCommand && trace.has(Channel::kTauCmd2);
  const Channel first = command ? Channel::kTauCmd1 : Channel::kTau1;
  const Channel second = command ? Channel::kTauCmd2 : Channel::kTau2;
  TorqueSpectrum out;
  const std::size_t n = trace.size();
  if (n < 2) return out;
  const auto t = trace[Channel::kT];
  const double dt = t[1] - t[0];
  if (!(dt > 0.0) || !std::isfinite(dt)) return out;
  const std::size_t size = spectrum_length(n);
  const std::size_t bins = size / 2 + 1;
  out.bin_width = 1.0 / (static_cast<double>(size) * dt);

  // Eigen's FFT keeps a plan (twiddle factors) per length, which costs as much to make as a
  // transform: each thread keeps the plan of the last length it used, up to kKeptLength
  // (0.8 MB), so that the runs of a worker, all of one length in a sweep, make it once.
  constexpr std::size_t kKeptLength = 65536;
  thread_local struct {
    Eigen::FFT<double> fft;
    std::size_t size = 0;
  } kept;
  if (kept.size != size) {
    kept.fft.impl().clear();
    kept.size = size;
  }
  kept.fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);

  std::vector<double> padded(size, 0.0);
  std::vector<std::complex<double>> transform(bins);
  const double scale = dt / static_cast<double>(n);
  for (const auto& [channel, psd] :
       {std::pair{first, &out.psd1}, std::pair{second, &out.psd2}}) {
    const auto tau = trace[channel];
    std::copy(tau.begin(), tau.end(), padded.begin());
    kept.fft.fwd(transform.data(), padded.data(), static_cast<Eigen::Index>(size));
    psd->resize(bins);
    for (std::size_t j = 0; j < bins; ++j) {
      const double weight = j == 0 || j == bins - 1 ? 1.0 : 2.0;
      (*psd)[j] = weight * std::norm(transform[j]) * scale;
    }
  }
  if (size > kKeptLength) {
    kept.fft.impl().clear();
    kept.size = 0;
  }
  return out;
}

Metrics compute_metrics(const Trace& trace, const MetricOptions& options) {
  Metrics m;
  const std::size_t n = trace.size();
  if (n == 0) return m;
  const auto t = trace[Channel::kT];
  const auto q1 = trace[Channel::kQ1], q2 = trace[Channel::kQ2];
  const auto qd1 = trace[Channel::kQd1], qd2 = trace[Channel::kQd2];
  const auto x = trace[Channel::kX], y = trace[Channel::kY];
  const auto xd = trace[Channel::kXd], yd = trace[Channel::kYd];
  const auto s1 = trace[Channel::kS1], s2 = trace[Channel::kS2];
  const auto tau1 = trace[Channel::kTau1], tau2 = trace[Channel::kTau2];

  double joint_sq = 0.0;
  double ee_sq = 0.0;
  std::size_t on_manifold = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double e1 = qd1[k] - q1[k];
    const double e2 = qd2[k] - q2[k];
    joint_sq += e1 * e1 + e2 * e2;
    m.max_joint_error = std::max({m.max_joint_error, std::abs(e1), std::abs(e2)});
    // Squares, not std::hypot: the values are bounded (tip within l1 + l2, |dq| below
    // kMaxJointSpeed), so nothing overflows, and hypot was 2 % of the paper scenario.
    const double dx = xd[k] - x[k];
    const double dy = yd[k] - y[k];
    const double ee2 = dx * dx + dy * dy;
    ee_sq += ee2;
    m.max_ee_error = std::max(m.max_ee_error, std::sqrt(ee2));
    if (std::sqrt(s1[k] * s1[k] + s2[k] * s2[k]) <= options.reach_threshold) {
      if (!m.first_reach_time) m.first_reach_time = t[k];
      if (!m.reaching_time) m.reaching_time = t[k];  // until a later sample leaves again
      ++on_manifold;
    } else {
      m.reaching_time.reset();
    }
    m.max_abs_tau = std::max({m.max_abs_tau, std::abs(tau1[k]), std::abs(tau2[k])});
    if (k + 1 < n) m.control_energy += (tau1[k] * tau1[k] + tau2[k] * tau2[k]) * (t[k + 1] - t[k]);
  }
  const double count = static_cast<double>(n);
  m.rms_joint_error = std::sqrt(joint_sq / count);
  m.rms_ee_error = std::sqrt(ee_sq / count);
  m.on_manifold_fraction = static_cast<double>(on_manifold) / count;
  m.final_ee_error = std::hypot(xd[n - 1] - x[n - 1], yd[n - 1] - y[n - 1]);
  const double span = t[n - 1] - t[0];
  if (span > 0.0) {
    m.switching_rate = static_cast<double>(sign_changes(s1) + sign_changes(s2)) / span;
  }
  const TorqueChattering applied = torque_chattering(trace, TorqueSignal::kApplied, options);
  m.torque_variation = applied.variation;
  m.rms_torque_rate = applied.rms_rate;
  m.chattering_power = applied.spectral.power;
  m.chattering_frequency = applied.spectral.frequency;
  const TorqueChattering command = command_is_applied(trace)
                                       ? applied
                                       : torque_chattering(trace, TorqueSignal::kCommand, options);
  m.torque_variation_cmd = command.variation;
  m.rms_torque_rate_cmd = command.rms_rate;
  m.chattering_power_cmd = command.spectral.power;
  m.chattering_frequency_cmd = command.spectral.frequency;
  return m;
}

}  // namespace smcsim
