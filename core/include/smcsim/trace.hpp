#pragma once

#include <array>
#include <cstddef>
#include <span>
#include <string_view>
#include <vector>

namespace smcsim {

/// Recorded channels, in storage order. Units: t s; q, qd rad; dq, dqd rad/s; s rad/s;
/// tau N·m; x, y (actual tip) and xd, yd (desired tip) m.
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
};
inline constexpr std::size_t kChannelCount = 17;
inline constexpr std::array<std::string_view, kChannelCount> kChannelNames = {
    "t",  "q1", "q2",   "dq1",  "dq2", "qd1", "qd2", "dqd1", "dqd2",
    "s1", "s2", "tau1", "tau2", "x",   "y",   "xd",  "yd"};

/// Sampled signals, one column per channel, all of the same length. The sample at t_k holds
/// the state at t_k and the torque applied from t_k on (zero-order hold).
struct Trace {
  std::array<std::vector<double>, kChannelCount> columns;

  [[nodiscard]] std::size_t size() const { return columns[0].size(); }
  [[nodiscard]] std::span<const double> operator[](Channel c) const {
    return columns[static_cast<std::size_t>(c)];
  }
  void reserve(std::size_t n) {
    for (auto& column : columns) column.reserve(n);
  }
};

}  // namespace smcsim
