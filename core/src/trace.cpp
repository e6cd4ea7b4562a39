#include "smcsim/trace.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

namespace smcsim {

Trace::Trace(std::size_t capacity, std::size_t channels) : channels_(channels) {
  if (channels != kIdealChannelCount && channels != kChannelCount) {
    throw std::invalid_argument("a trace has " + std::to_string(kIdealChannelCount) + " or " +
                                std::to_string(kChannelCount) + " channels, not " +
                                std::to_string(channels));
  }
  reserve(capacity);
}

Trace Trace::from_columns(std::span<const std::vector<double>> columns) {
  if (columns.size() != kIdealChannelCount && columns.size() != kChannelCount) {
    throw std::invalid_argument("a trace has " + std::to_string(kIdealChannelCount) + " or " +
                                std::to_string(kChannelCount) + " columns, got " +
                                std::to_string(columns.size()));
  }
  const std::size_t n = columns[0].size();
  for (std::size_t c = 1; c < columns.size(); ++c) {
    if (columns[c].size() != n) {
      throw std::invalid_argument("trace column " + std::string(kChannelNames[c]) + " has " +
                                  std::to_string(columns[c].size()) + " samples, column t has " +
                                  std::to_string(n));
    }
  }
  Trace trace(n, columns.size());
  for (std::size_t c = 0; c < columns.size(); ++c) {
    std::copy(columns[c].begin(), columns[c].end(), trace.data_.get() + c * trace.capacity_);
  }
  trace.size_ = n;
  return trace;
}

Trace::Trace(const Trace& other) : Trace(other.size_, other.channels_) {
  other.copy_samples(data_.get(), capacity_);
  size_ = other.size_;
}

Trace& Trace::operator=(const Trace& other) {
  if (this != &other) *this = Trace(other);
  return *this;
}

Trace::Trace(Trace&& other) noexcept
    : data_(std::move(other.data_)),
      capacity_(std::exchange(other.capacity_, 0)),
      size_(std::exchange(other.size_, 0)),
      channels_(other.channels_) {}

Trace& Trace::operator=(Trace&& other) noexcept {
  data_ = std::move(other.data_);
  capacity_ = std::exchange(other.capacity_, 0);
  size_ = std::exchange(other.size_, 0);
  channels_ = other.channels_;
  return *this;
}

void Trace::reserve(std::size_t n) {
  if (n <= capacity_) return;
  // for_overwrite: every sample is written before it is read, so no need to zero 17 n doubles.
  auto data = std::make_unique_for_overwrite<double[]>(channels_ * n);
  copy_samples(data.get(), n);
  data_ = std::move(data);
  capacity_ = n;
}

void Trace::copy_samples(double* to, std::size_t stride) const {
  for (std::size_t c = 0; c < channels_; ++c) {
    const std::span<const double> from = column(c);
    std::copy(from.begin(), from.end(), to + c * stride);
  }
}

bool operator==(const Trace& a, const Trace& b) {
  if (a.size_ != b.size_ || a.channels_ != b.channels_) return false;
  if (a.size_ == 0) return true;
  for (std::size_t c = 0; c < a.channels_; ++c) {
    if (std::memcmp(a.column(c).data(), b.column(c).data(), a.size_ * sizeof(double)) != 0) {
      return false;
    }
  }
  return true;
}

}  // namespace smcsim
