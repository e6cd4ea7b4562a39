#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "smcsim/trace.hpp"

namespace smcsim {

/// Tracking quality and chattering of one run, computed over the recorded samples k = 0..n-1.
///
/// The chattering measures below come from the recorded samples, as every metric here does:
/// with record_every = m > 1 they see the torque every m control periods, so chattering faster
/// than 1 / (2 m Ts) aliases. Measure chattering with record_every = 1.
struct Metrics {
  double rms_joint_error = 0.0;         ///< rad, sqrt(mean_k ||q_d - q||²)
  double max_joint_error = 0.0;         ///< rad, max_k max_i |q_d,i - q_i|
  double rms_ee_error = 0.0;            ///< m, sqrt(mean_k ||x_d - x||²), tip distance
  double max_ee_error = 0.0;            ///< m, max_k ||x_d - x||
  double final_ee_error = 0.0;          ///< m, ||x_d - x|| at the last sample
  /// s, the time from which the run stays on the manifold: the first t_k such that
  /// ||s_j|| <= threshold for every j >= k, up to the last sample. None when the last sample
  /// is above the threshold (the run never settles, or leaves the manifold and does not come
  /// back). 0 for a run on the manifold throughout.
  std::optional<double> reaching_time;
  /// s, the first t_k with ||s_k|| <= threshold, whether or not the run stays there; none if
  /// never. At most reaching_time.
  std::optional<double> first_reach_time;
  /// 1, in [0, 1]: the fraction of the samples with ||s_k|| <= threshold, the fraction of the
  /// run spent on the manifold (to 1 / n with the uniform spacing of the record). 0 when empty.
  double on_manifold_fraction = 0.0;
  double max_abs_tau = 0.0;             ///< N·m, max over k and i of |tau_i|
  double control_energy = 0.0;          ///< N²·m²·s, Σ_{k<n-1} ||tau_k||² (t_{k+1} - t_k)
  double torque_variation = 0.0;  ///< N·m/s, Σ_k Σ_i |tau_{k+1,i} - tau_{k,i}| / (t_last - t_0)
  /// N·m/s, sqrt( mean_{k<n-1} ||(tau_{k+1} - tau_k) / (t_{k+1} - t_k)||² ): with the uniform
  /// spacing Ts' = t_{k+1} - t_k (Ts' = Ts · record_every), sqrt(mean_k ||Δtau_k||²) / Ts'.
  /// 0 with fewer than 2 samples.
  double rms_torque_rate = 0.0;
  /// 1, in [0, 1]: Σ_i Σ_{f_j > fc} P_i(f_j) / Σ_i Σ_j P_i(f_j), the fraction of the power of
  /// tau_1 and tau_2 above the cutoff fc (MetricOptions::chattering_cutoff), over the one-sided
  /// spectrum of torque_spectrum(), DC included in the denominator. 0 when the torque is
  /// identically zero, when fc is at or above the Nyquist frequency of the record (no bin lies
  /// above it), and with fewer than 2 samples.
  double chattering_power = 0.0;
  /// Hz, the frequency of the largest Σ_i P_i(f_j) with f_j > fc, refined by a parabola through
  /// the logarithms of that bin and its two neighbours when it is a local maximum (the bin
  /// alone is within 0.5 Δf of a pure sine's frequency; refined within 0.3 Δf for any padding,
  /// at most 0.27 Δf measured). None when the power above fc is at most 1e-12 of the total
  /// (round-off: nothing above fc). With little power above fc it is the strongest leakage
  /// bin, near fc: read it together with chattering_power.
  std::optional<double> chattering_frequency;
  /// 1/s, (number of sign changes of s_1 + those of s_2) / (t_last - t_0). A sign change is a
  /// sample whose sign differs from the last non-zero sign before it: exact zeros are skipped,
  /// so +, 0, - is one change and +, 0, + none. 0 with fewer than 2 samples. s is what the
  /// controller computed (from the measurement), the same for the command and the arm.
  double switching_rate = 0.0;

  /// The chattering measures above are of tau, the torque acting on the arm (motor and gear
  /// wear, what excites the links). These are the same of tau_cmd, the controller's command
  /// (amplifier switching), defined alike over the tau_cmd channels. Equal to the ones above
  /// for a trace without them (an ideal actuator: the command is the torque).
  double torque_variation_cmd = 0.0;  ///< N·m/s
  double rms_torque_rate_cmd = 0.0;   ///< N·m/s
  double chattering_power_cmd = 0.0;  ///< 1
  std::optional<double> chattering_frequency_cmd;  ///< Hz
};

/// What compute_metrics needs besides the trace (SimulationOptions holds both for a job).
struct MetricOptions {
  /// rad/s, ||s|| at or below which the run counts as on the manifold (the reaching metrics)
  double reach_threshold = 0.1;
  double chattering_cutoff = 10.0;  ///< Hz, fc of chattering_power and chattering_frequency
};

/// One-sided power spectral density of tau_1 and tau_2 over the recorded samples.
///
/// The n samples, taken as uniformly spaced by Δt = t_1 - t_0, are zero-padded to
/// N = spectrum_length(n) and transformed with a real-input FFT (Eigen's kissfft),
/// T_i(f_j) = Σ_k tau_i,k e^{-2πi jk/N}, at f_j = j Δf, Δf = 1 / (N Δt), j = 0..N/2 (the last
/// is the Nyquist frequency 1 / (2 Δt)). No window: the record is rectangular, so a
/// low-frequency torque that does not end where it starts leaks a fraction of order
/// 1 / (π² fc n Δt) of its power above fc (0.2 % of a constant torque over 5 s, fc = 10 Hz).
///
///   P_i(f_j) = w_j |T_i(f_j)|² Δt / n   ((N·m)²/Hz),  w_j = 1 at DC and Nyquist, 2 otherwise,
///
/// so that Σ_j P_i(f_j) Δf = (1/n) Σ_k tau_i,k², the mean square torque (Parseval).
struct TorqueSpectrum {
  double bin_width = 0.0;    ///< Hz, Δf; 0 when empty
  std::vector<double> psd1;  ///< (N·m)²/Hz of tau_1 at f_j = j Δf, j = 0..N/2
  std::vector<double> psd2;  ///< (N·m)²/Hz of tau_2
  [[nodiscard]] std::size_t size() const { return psd1.size(); }
  [[nodiscard]] double frequency(std::size_t j) const { return static_cast<double>(j) * bin_width; }
};

/// The spectrum above; empty (no bins) with fewer than 2 samples or a non-increasing t.
/// Allocates its result; each thread keeps the FFT plan of the last length it used (up to
/// 65536 points).
TorqueSpectrum torque_spectrum(const Trace& trace);

/// Which torque a spectrum is of.
enum class TorqueSignal {
  kApplied,  ///< tau1, tau2: acting on the arm
  kCommand,  ///< tau_cmd1, tau_cmd2: the controller's command (tau1, tau2 in a trace without)
};
/// torque_spectrum() of the chosen torque.
TorqueSpectrum torque_spectrum(const Trace& trace, TorqueSignal signal);

/// The FFT length for n samples: the smallest multiple of 4 that is >= n and has no prime
/// factor above 5 (5001 -> 5120). kissfft has butterflies for 2, 3, 4 and 5 and its real-input
/// transform wants a multiple of 4; a prime factor p > 5 would cost O(N·p). Within about
/// 2.5 % of n for n > 1000, where the next power of two can be almost 2n (5001 -> 8192: a
/// transform 1.7 times as long).
std::size_t spectrum_length(std::size_t n);

/// Metrics of a trace. An empty trace gives all zeros and no reaching times or chattering
/// frequency. With one sample per control period (record_every = 1) control_energy is exact
/// for the held torque. Allocates the spectrum's buffers (O(n), after the simulation's step
/// loop).
Metrics compute_metrics(const Trace& trace, const MetricOptions& options);

}  // namespace smcsim
