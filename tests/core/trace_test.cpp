#include "smcsim/trace.hpp"

#include <gtest/gtest.h>

#include <array>
#include <stdexcept>
#include <vector>

namespace smcsim {
namespace {

// Sample k of a test trace: channel c holds 100 c + k, so a mixed-up channel or index shows.
Sample sample(std::size_t k) {
  Sample s{};
  for (std::size_t c = 0; c < kIdealChannelCount; ++c) s[c] = 100.0 * static_cast<double>(c) + static_cast<double>(k);
  return s;
}

void expect_samples(const Trace& trace, std::size_t n) {
  ASSERT_EQ(trace.size(), n);
  for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
    ASSERT_EQ(trace.column(c).size(), n);
    for (std::size_t k = 0; k < n; ++k) {
      ASSERT_EQ(trace.column(c)[k], sample(k)[c]) << kChannelNames[c] << " at " << k;
    }
  }
}

TEST(Trace, PushBackKeepsEveryChannelThroughReallocations) {
  Trace trace;  // no capacity: grows 16, 32, 64, ...
  for (std::size_t k = 0; k < 1000; ++k) trace.push_back(sample(k));
  expect_samples(trace, 1000);
  EXPECT_EQ(trace[Channel::kTau2][7], sample(7)[static_cast<std::size_t>(Channel::kTau2)]);
}

TEST(Trace, ReservedCapacityIsKeptUntilFull) {
  Trace trace(100);
  for (std::size_t k = 0; k < 100; ++k) trace.push_back(sample(k));
  EXPECT_EQ(trace.capacity(), 100u);
  trace.push_back(sample(100));
  EXPECT_GT(trace.capacity(), 100u);
  expect_samples(trace, 101);
}

TEST(Trace, FromColumnsRoundTripsAndRejectsUnequalLengths) {
  std::array<std::vector<double>, kIdealChannelCount> columns;
  for (std::size_t k = 0; k < 5; ++k) {
    for (std::size_t c = 0; c < kIdealChannelCount; ++c) columns[c].push_back(sample(k)[c]);
  }
  expect_samples(Trace::from_columns(columns), 5);
  columns[static_cast<std::size_t>(Channel::kYd)].pop_back();
  EXPECT_THROW(Trace::from_columns(columns), std::invalid_argument);
}

// The 23 channels of a run with an actuator or sensor section.
Sample full_sample(std::size_t k) {
  Sample s{};
  for (std::size_t c = 0; c < kChannelCount; ++c) s[c] = 100.0 * static_cast<double>(c) + static_cast<double>(k);
  return s;
}

TEST(Trace, AFullTraceKeepsItsCommandAndMeasurementChannelsThroughCopiesAndGrowth) {
  Trace trace(4, kChannelCount);
  for (std::size_t k = 0; k < 100; ++k) trace.push_back(full_sample(k));
  ASSERT_EQ(trace.channel_count(), kChannelCount);
  EXPECT_TRUE(trace.has(Channel::kDq2Meas));
  const Trace copy = trace;
  EXPECT_TRUE(copy == trace);
  for (std::size_t k = 0; k < 100; ++k) {
    ASSERT_EQ(copy.sample(k), full_sample(k)) << k;
    ASSERT_EQ(copy[Channel::kTauCmd1][k], full_sample(k)[static_cast<std::size_t>(Channel::kTauCmd1)]);
  }
  // The same first 17 channels, fewer channels: not the same trace.
  Trace ideal;
  for (std::size_t k = 0; k < 100; ++k) ideal.push_back(full_sample(k));
  EXPECT_FALSE(ideal.has(Channel::kTauCmd1));
  EXPECT_FALSE(ideal == trace);
  EXPECT_EQ(ideal.sample(3)[static_cast<std::size_t>(Channel::kTauCmd1)], 0.0)
      << "past its channels a sample reads 0";
}

TEST(Trace, FromColumnsTakesSeventeenOrTwentyThreeColumns) {
  std::vector<std::vector<double>> columns(kChannelCount, std::vector<double>{1.0, 2.0});
  EXPECT_EQ(Trace::from_columns(columns).channel_count(), kChannelCount);
  columns.resize(kIdealChannelCount);
  EXPECT_EQ(Trace::from_columns(columns).channel_count(), kIdealChannelCount);
  columns.resize(18);
  EXPECT_THROW(Trace::from_columns(columns), std::invalid_argument);
  EXPECT_THROW(Trace(10, 18), std::invalid_argument);
}

TEST(Trace, CopiesAreEqualAndIndependent) {
  Trace a;
  for (std::size_t k = 0; k < 20; ++k) a.push_back(sample(k));
  Trace b = a;
  EXPECT_TRUE(a == b);
  b.push_back(sample(20));
  EXPECT_FALSE(a == b);
  expect_samples(a, 20);
  Trace c;
  c = b;
  expect_samples(c, 21);
}

TEST(Trace, MoveLeavesTheSourceEmpty) {
  Trace a;
  for (std::size_t k = 0; k < 3; ++k) a.push_back(sample(k));
  Trace b = std::move(a);
  expect_samples(b, 3);
  EXPECT_TRUE(a.empty());  // NOLINT(bugprone-use-after-move): the moved-from state is specified
  EXPECT_EQ(a.column(0).size(), 0u);
}

TEST(Trace, EqualityIsBitForBit) {
  Trace a, b;
  Sample s{};
  a.push_back(s);
  s[3] = -0.0;
  b.push_back(s);
  EXPECT_FALSE(a == b);  // 0.0 == -0.0 as numbers, but a trace is compared bit for bit
  EXPECT_TRUE(Trace() == Trace());
}

}  // namespace
}  // namespace smcsim
