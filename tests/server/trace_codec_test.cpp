#include "store/trace_codec.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <string>

#include "controller_params.hpp"
#include "scenarios.hpp"
#include "jobs/job_spec.hpp"
#include "store/sqlite_store.hpp"
#include "store_claims.hpp"
#include "temp_dir.hpp"
#include "smcsim/desired_path.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim::server {
namespace {

std::uint32_t mask(std::initializer_list<Channel> channels) {
  std::uint32_t m = 0;
  for (const Channel c : channels) m |= 1U << static_cast<std::size_t>(c);
  return m;
}
const std::uint32_t kState = mask({Channel::kQ1, Channel::kQ2, Channel::kDq1, Channel::kDq2});

// Encodes both ways, decodes, and compares bit for bit (Trace's operator== compares bits).
void expect_round_trip(const Scenario& s, const Trace& trace) {
  const EncodedTrace compact = encode_trace(trace, &s);
  EXPECT_TRUE(decode_trace(compact.header, compact.blocks, &s) == trace);
  const TraceHeader again = TraceHeader::parse(compact.header.serialize());
  EXPECT_EQ(again.checksum, compact.header.checksum);
  EXPECT_EQ(again.stored, compact.header.stored);
  EXPECT_TRUE(decode_trace(again, compact.blocks, &s) == trace);
  const EncodedTrace alone = encode_trace(trace, nullptr);
  EXPECT_FALSE(alone.header.replayed);
  EXPECT_TRUE(decode_trace(alone.header, alone.blocks, nullptr) == trace);
}

// The 23-channel trace of a run with an actuator and a sensor: stored whole (the replay cannot
// recompute what a measured loop did), the channel count in header bytes 6-7.
Scenario measured_loop() {
  Scenario s;
  s.simulation.duration = 0.5;
  s.actuator.time_constant = {0.005, 0.005};
  s.sensor.resolution = {1e-4, 1e-4};
  s.sensor.velocity = VelocityEstimate::kDifference;
  s.sensor.noise.q = {1e-5, 1e-5};
  s.sensor.noise.seed = 9;
  return s;
}

TEST(TraceCodec, AMeasuredLoopsTraceIsStoredWholeWithItsChannelCount) {
  const Scenario s = measured_loop();
  const Result r = simulate(s);
  ASSERT_EQ(r.trace.channel_count(), kChannelCount);
  const EncodedTrace e = encode_trace(r.trace, &s);
  EXPECT_FALSE(e.header.replayed) << "a scenario does not make it replayable";
  EXPECT_EQ(e.header.channels, kChannelCount);
  EXPECT_EQ(e.header.stored, (1U << kChannelCount) - 1);
  const std::string bytes = e.header.serialize();
  EXPECT_EQ(static_cast<unsigned char>(bytes[6]), kChannelCount);
  EXPECT_EQ(static_cast<unsigned char>(bytes[7]), 0);
  const TraceHeader again = TraceHeader::parse(bytes);
  EXPECT_EQ(again.channels, kChannelCount);
  const Trace decoded = decode_trace(again, e.blocks, nullptr);
  EXPECT_EQ(decoded.channel_count(), kChannelCount);
  EXPECT_TRUE(decoded == r.trace);
  EXPECT_EQ(trace_checksum(r.trace), e.header.checksum);
}

TEST(TraceCodec, AnIdealTracesHeaderStillWritesZeroForItsSeventeenChannels) {
  // Every header before the extra channels had 0 in bytes 6-7: 0 reads as 17, and 17 is
  // written as 0, so an old trace's header and a new ideal one's are byte for byte alike.
  const Scenario s;
  const EncodedTrace e = encode_trace(simulate(s).trace, &s);
  const std::string bytes = e.header.serialize();
  EXPECT_EQ(bytes[6], 0);
  EXPECT_EQ(bytes[7], 0);
  EXPECT_EQ(TraceHeader::parse(bytes).channels, kIdealChannelCount);
  // 18 channels, or 23 replayed, is no header this build writes.
  std::string eighteen = bytes;
  eighteen[6] = 18;
  EXPECT_THROW(TraceHeader::parse(eighteen), TraceCorrupt);
  std::string replayed_full = bytes;
  replayed_full[6] = static_cast<char>(kChannelCount);
  EXPECT_THROW(TraceHeader::parse(replayed_full), TraceCorrupt);
}

TEST(TraceCodec, StoresThePaperJobInAtMost100kBAndDecodesItBitForBit) {
  const Scenario s;
  const Result r = simulate(s);
  const EncodedTrace e = encode_trace(r.trace, &s);
  EXPECT_EQ(e.header.stored, kState);  // everything else is recomputed
  EXPECT_TRUE(e.header.replayed);
  EXPECT_EQ(e.header.samples, 5001);
  EXPECT_EQ(e.blocks.size(), 1u);
  // Issue 15's budget for the paper job's trace in the database (17 x 5001 doubles = 680 kB).
  EXPECT_LE(e.bytes(), 100'000u);
  expect_round_trip(s, r.trace);
  // A shared desired path gives the same encoding.
  const DesiredPath path = precompute_desired_path(s);
  const EncodedTrace shared = encode_trace(r.trace, &s, &path);
  EXPECT_EQ(shared.blocks, e.blocks);
}

class TraceCodecLaws : public ::testing::TestWithParam<Controller> {};

TEST_P(TraceCodecLaws, RoundTripsEveryRecordingAcrossBlocks) {
  Scenario s;
  s.controller = GetParam();
  s.trajectory = Line{};
  s.payload = 0.7;
  s.disturbance.amplitude = Eigen::Vector2d(1.0, 2.0);
  s.disturbance.frequency = 3.0;
  s.torque_limit = Eigen::Vector2d(45.0, 15.0);
  s.simulation.duration = 20.0;  // 20,001 samples: three blocks
  const Trace trace = simulate(s).trace;
  const EncodedTrace e = encode_trace(trace, &s);
  EXPECT_EQ(e.blocks.size(), 3u);
  EXPECT_EQ(e.header.stored, kState);
  expect_round_trip(s, trace);

  s.simulation.duration = 5.0;
  s.simulation.record_every = 7;
  const Trace sparse = simulate(s).trace;
  const EncodedTrace es = encode_trace(sparse, &s);
  if (std::holds_alternative<SuperTwisting>(s.controller)) {
    // Its integral ran at unrecorded instants: tau is stored; s, a function of the state and
    // the desired state, is still replayed.
    EXPECT_EQ(es.header.stored, kState | mask({Channel::kTau1, Channel::kTau2}));
  } else {
    EXPECT_EQ(es.header.stored, kState);
  }
  expect_round_trip(s, sparse);
}

INSTANTIATE_TEST_SUITE_P(Controllers, TraceCodecLaws, testing::kAllControllers,
                         testing::controller_name);

TEST(TraceCodec, RoundTripsADivergedRunAndAnEmptyTrace) {
  const Scenario diverging = testing::diverging_scenario();
  const Result r = simulate(diverging);
  ASSERT_EQ(r.outcome, Outcome::kDiverged);
  expect_round_trip(diverging, r.trace);
  const EncodedTrace empty = encode_trace(Trace{}, &diverging);
  EXPECT_TRUE(empty.blocks.empty());
  EXPECT_TRUE(decode_trace(empty.header, empty.blocks, &diverging).empty());
}

TEST(TraceCodec, RoundTripsEveryValidJobOfTheSchemaCorpusThroughTheStore) {
  testing::TempDir dir;
  SqliteStore store(dir.file("corpus.db"));
  std::ifstream in(SMCSIM_SCHEMA_CORPUS);
  ASSERT_TRUE(in);
  const nlohmann::json corpus = nlohmann::json::parse(in);
  int jobs = 0;
  for (const nlohmann::json& c : corpus) {
    if (c.at("target") != "job" || !c.at("valid").get<bool>()) continue;
    SCOPED_TRACE(c.at("name").get<std::string>());
    // Schema-valid is not always simulable (the server answers those with 422).
    Result r;
    JobSpec spec;
    try {
      spec = parse_job_spec(c.at("body"));
    } catch (const std::exception&) {  // ApiError or InputError: a 4xx of the API
      continue;
    }
    try {
      r = simulate(spec.scenario);
    } catch (const InputError&) {
      continue;
    }
    expect_round_trip(spec.scenario, r.trace);
    // And through the database, as the runner stores it and a download reads it.
    const std::string id = "job" + std::to_string(jobs);
    store.insert(id, std::nullopt, "{}", std::nullopt, "c", std::nullopt,
                 kUnlimitedQueue);
    const std::int64_t attempt = testing::claim_next(store, id);
    const EncodedTrace encoded = encode_trace(r.trace, &spec.scenario);
    ASSERT_TRUE(store.finish(
        id, JobOutcome{attempt, kSucceeded, "f", "{}", "{}", std::nullopt, &encoded}));
    const std::optional<TraceInfo> info = store.trace_info(id);
    ASSERT_TRUE(info);
    std::vector<std::string> blocks;
    for (std::int64_t b = 0; b < info->header.blocks(); ++b) {
      blocks.push_back(store.trace_block(info->job_seq, b).value());
    }
    EXPECT_TRUE(decode_trace(info->header, blocks, &spec.scenario) == r.trace);
    ++jobs;
  }
  EXPECT_GT(jobs, 10);
}

TEST(TraceCodec, TraceChecksumIsTheHeadersWithoutEncoding) {
  const Scenario paper;
  const Trace trace = simulate(paper).trace;
  EXPECT_EQ(trace_checksum(trace), encode_trace(trace, &paper).header.checksum);
  EXPECT_EQ(trace_checksum(trace), encode_trace(trace, nullptr).header.checksum);
  EXPECT_EQ(trace_checksum(Trace{}), encode_trace(Trace{}, &paper).header.checksum);
  // One bit of one sample changes it.
  std::array<std::vector<double>, kIdealChannelCount> columns;
  for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
    columns[c].assign(trace.column(c).begin(), trace.column(c).end());
  }
  columns[static_cast<std::size_t>(Channel::kTau1)][2500] =
      std::nextafter(columns[static_cast<std::size_t>(Channel::kTau1)][2500], 1e9);
  EXPECT_NE(trace_checksum(Trace::from_columns(columns)), trace_checksum(trace));
}

TEST(TraceCodec, RefusesCorruptBlocksAndTheWrongScenario) {
  const Scenario s;
  const Trace trace = simulate(s).trace;
  const EncodedTrace e = encode_trace(trace, &s);
  std::vector<std::string> flipped = e.blocks;
  flipped[0][flipped[0].size() / 2] ^= 0x10;
  EXPECT_THROW(decode_trace(e.header, flipped, &s), TraceCorrupt);
  std::vector<std::string> cut = e.blocks;
  cut[0].resize(cut[0].size() / 2);
  EXPECT_THROW(decode_trace(e.header, cut, &s), TraceCorrupt);
  EXPECT_THROW(decode_trace(e.header, {}, &s), TraceCorrupt);
  // Another law recomputes other torques: the checksum tells.
  Scenario other = s;
  other.controller = UnitVector{{10.0, 10.0}, 51.0, 0.0};
  EXPECT_THROW(decode_trace(e.header, e.blocks, &other), TraceCorrupt);
  EXPECT_THROW(decode_trace(e.header, e.blocks, nullptr), std::invalid_argument);
  EXPECT_THROW(TraceHeader::parse("SMTR"), TraceCorrupt);
  std::string header = e.header.serialize();
  header[4] = 9;  // format 9
  EXPECT_THROW(TraceHeader::parse(header), TraceCorrupt);
}

TEST(TraceCodec, RefusesASampleCountThatWouldOverflowTheBlockCount) {
  // The fuzzer's find: samples = 2^63 - 14 made blocks() overflow (UB) instead of being refused.
  const Scenario s;
  TraceHeader h = encode_trace(simulate(s).trace, &s).header;
  h.samples = std::numeric_limits<std::int64_t>::max() - 13;
  EXPECT_THROW(TraceHeader::parse(h.serialize()), TraceCorrupt);
  h.samples = std::int64_t{1} << 41;
  EXPECT_THROW(TraceHeader::parse(h.serialize()), TraceCorrupt);
  h.samples = kMaxSamples;  // the longest trace a job may record parses: 10^6 / 8192 -> 123
  EXPECT_EQ(TraceHeader::parse(h.serialize()).blocks(), 123);
}

}  // namespace
}  // namespace smcsim::server
