#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

namespace smcsim {

/// Recorded channels, in storage order. Units: t s; q, qd rad; dq, dqd rad/s; s rad/s;
/// tau N·m; x, y (actual tip) and xd, yd (desired tip) m. tau is the torque acting on the arm
/// (after the actuator). The last six exist only in the trace of a run with an actuator or
/// sensor section (Scenario::channel_count()): tau_cmd, the controller's command after the
/// torque limit, N·m; q_meas, dq_meas, what the controller read, rad and rad/s.
enum class Channel : std::size_t {
  kT,
  kQ1,
  kQ2,
  kDq1,
  kDq2,
  kQd1,
  kQd2,
  kDqd1,
  kDqd2,
  kS1,
  kS2,
  kTau1,
  kTau2,
  kX,
  kY,
  kXd,
  kYd,
  kTauCmd1,
  kTauCmd2,
  kQ1Meas,
  kQ2Meas,
  kDq1Meas,
  kDq2Meas,
};
/// Every channel a trace can hold.
inline constexpr std::size_t kChannelCount = 23;
/// The channels of a run with the ideal actuator and sensor (the paper's): t through yd.
inline constexpr std::size_t kIdealChannelCount = 17;
inline constexpr std::array<std::string_view, kChannelCount> kChannelNames = {
    "t",  "q1", "q2",   "dq1",  "dq2", "qd1", "qd2", "dqd1", "dqd2",
    "s1", "s2", "tau1", "tau2", "x",   "y",   "xd",  "yd", "tau_cmd1", "tau_cmd2",
    "q1_meas", "q2_meas", "dq1_meas", "dq2_meas"};

/// One sample: a value per channel, in Channel order; a trace of kIdealChannelCount channels
/// uses the first kIdealChannelCount (the rest are 0).
using Sample = std::array<double, kChannelCount>;

/// Sampled signals: kChannelCount channels of the same length. The sample at t_k holds the
/// state at t_k and the torque applied from t_k on (zero-order hold).
///
/// Stored channel by channel in one block, not one allocation per channel: glibc returns a
/// freed block of this size to the kernel only past its (adaptive) trim threshold, so a process
/// that simulates again reuses the pages; with 17 separate 40 kB columns it trimmed and
/// page-faulted them in again on every run (0.28 ms of the paper scenario's 2.07 ms).
class Trace {
 public:
  Trace() = default;
  /// Empty, of `channels` channels (kIdealChannelCount or kChannelCount), with room for
  /// `capacity` samples before push_back reallocates.
  explicit Trace(std::size_t capacity, std::size_t channels = kIdealChannelCount);
  /// From whole columns in Channel order, kIdealChannelCount or kChannelCount of them; throws
  /// std::invalid_argument unless all have the same length.
  static Trace from_columns(std::span<const std::vector<double>> columns);

  Trace(const Trace& other);
  Trace& operator=(const Trace& other);
  Trace(Trace&& other) noexcept;
  Trace& operator=(Trace&& other) noexcept;
  ~Trace() = default;

  [[nodiscard]] std::size_t size() const { return size_; }
  [[nodiscard]] bool empty() const { return size_ == 0; }
  [[nodiscard]] std::size_t capacity() const { return capacity_; }
  /// Channels held: kIdealChannelCount, or kChannelCount with the command and measurement.
  [[nodiscard]] std::size_t channel_count() const { return channels_; }
  [[nodiscard]] bool has(Channel c) const { return static_cast<std::size_t>(c) < channels_; }

  /// Channel c's samples, oldest first.
  [[nodiscard]] std::span<const double> operator[](Channel c) const {
    return column(static_cast<std::size_t>(c));
  }
  /// The same by index into kChannelNames.
  [[nodiscard]] std::span<const double> column(std::size_t c) const {
    return {data_.get() + c * capacity_, size_};
  }

  /// Sample k (k < size()), every channel in Channel order (0 past channel_count()).
  [[nodiscard]] Sample sample(std::size_t k) const {
    Sample s{};
    for (std::size_t c = 0; c < channels_; ++c) s[c] = data_[c * capacity_ + k];
    return s;
  }

  /// Appends one sample; doubles the capacity when full. No allocation while size() <
  /// capacity(), so the simulator's step loop, which sizes the trace first, never allocates.
  void push_back(const Sample& sample) {
    if (size_ == capacity_) reserve(capacity_ == 0 ? 16 : 2 * capacity_);
    double* at = data_.get() + size_;
    if (channels_ == kIdealChannelCount) {
      // A constant count: the stores unrolled, as in the step loop before extra channels.
      for (std::size_t c = 0; c < kIdealChannelCount; ++c) at[c * capacity_] = sample[c];
    } else {
      for (std::size_t c = 0; c < kChannelCount; ++c) at[c * capacity_] = sample[c];
    }
    ++size_;
  }
  /// Room for at least n samples; keeps the samples.
  void reserve(std::size_t n);

  /// Same channels and samples, bit for bit (so -0.0 differs from 0.0 and a NaN equals itself).
  friend bool operator==(const Trace& a, const Trace& b);

 private:
  // Copies the samples into `to`, channel c from to[c * stride], stride >= size_.
  void copy_samples(double* to, std::size_t stride) const;

  // Channel c's samples are data_[c * capacity_ + k] for k < size_.
  std::unique_ptr<double[]> data_;
  std::size_t capacity_ = 0;
  std::size_t size_ = 0;
  std::size_t channels_ = kIdealChannelCount;
};

}  // namespace smcsim
