#pragma once
// The stored form of a trace (format 1): blocks of samples, each a zstd frame of byte-shuffled
// prediction residuals, so that a trace decodes in order with one block in memory.
//
// With the job's scenario, only q and dq are stored, as the difference (of their bit patterns,
// as integers) to TraceReplay's prediction from the previous sample; every other channel is
// recomputed by TraceReplay, which calls what the simulation called. The encoder checks that
// recomputation bit for bit and stores any channel it cannot reproduce (super-twisting's s and
// tau with record_every > 1), so the format is lossless whatever the run. Without a scenario
// (traces migrated from schema 3), and for the 23-channel trace of a run with an actuator or
// sensor section (whose controller saw a measurement the replay cannot recompute), every
// channel is stored, each against a linear extrapolation of its last two samples. A checksum of every sample's bits is kept and checked
// once the last block is decoded, so a core whose rounding changed cannot serve a trace that
// differs from the one simulated.

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"
#include "smcsim/trace.hpp"
#include "smcsim/trace_replay.hpp"

namespace smcsim::server {

/// Samples a block holds (the last block of a trace fewer): 1.1 MB decoded at most.
inline constexpr std::int64_t kTraceBlockSamples = 8192;

/// A stored trace does not decode: corrupt data, or a checksum that differs.
class TraceCorrupt : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The fixed part of a stored trace.
struct TraceHeader {
  static constexpr std::uint8_t kFormat = 1;
  std::int64_t samples = 0;
  std::int64_t block_samples = kTraceBlockSamples;
  std::uint32_t stored = 0;  ///< bit c set: channel c (Channel order) is stored
  /// Channels of the trace: kIdealChannelCount, or kChannelCount for a run with an actuator or
  /// sensor section (stored whole: never replayed). Bytes 6-7 of the header, 0 for 17.
  std::size_t channels = kIdealChannelCount;
  bool replayed = false;     ///< the rest is recomputed: decoding needs the scenario
  std::uint64_t checksum = 0;

  [[nodiscard]] std::int64_t blocks() const {
    return (samples + block_samples - 1) / block_samples;
  }
  [[nodiscard]] std::string serialize() const;
  /// Throws TraceCorrupt for anything but a format-1 header.
  static TraceHeader parse(std::string_view bytes);
};

/// A trace as the store keeps it.
struct EncodedTrace {
  TraceHeader header;
  std::vector<std::string> blocks;  ///< header.blocks() zstd frames
  [[nodiscard]] std::size_t bytes() const;
};

/// Encodes `trace`. With `scenario` (the validated scenario that produced it; `desired` its
/// shared path, or null) the compact form, else the self-contained one.
EncodedTrace encode_trace(const Trace& trace, const Scenario* scenario,
                          const DesiredPath* desired = nullptr);

/// TraceHeader::checksum of `trace`, without encoding it: what a re-simulation of an evicted
/// trace is checked against (equal, with as many samples: bit for bit the trace stored).
std::uint64_t trace_checksum(const Trace& trace);

/// trace_checksum() accumulated a sample at a time, for samples never held together.
class TraceChecksum {
 public:
  /// Over the first `channels` channels of each sample (the trace's channel_count()).
  explicit TraceChecksum(std::size_t channels = kIdealChannelCount) : channels_(channels) {}
  void add(const Sample& sample);
  [[nodiscard]] std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = 0xcbf29ce484222325ULL;  // FNV-1a's offset basis
  std::size_t channels_;
};

/// Decodes a stored trace block by block, in order.
class TraceDecoder {
 public:
  /// `scenario` must be the job's when header.replayed (std::invalid_argument if null), and
  /// outlive the decoder.
  TraceDecoder(const TraceHeader& header, const Scenario* scenario);

  [[nodiscard]] const TraceHeader& header() const { return header_; }
  /// Index of the block next_block() expects.
  [[nodiscard]] std::int64_t next_block_index() const { return block_; }
  [[nodiscard]] bool done() const { return block_ == header_.blocks(); }

  /// Decodes block next_block_index() from its stored bytes into `out` (replaced). Throws
  /// TraceCorrupt when the bytes do not decode, or when the last block's checksum differs.
  void next_block(std::string_view data, std::vector<Sample>& out);

 private:
  TraceHeader header_;
  const Scenario* scenario_;
  std::optional<TraceReplay> replay_;
  std::int64_t block_ = 0;
  Sample previous_{};
  Sample before_previous_{};
  std::uint64_t checksum_;
  std::vector<std::uint8_t> buffer_;
};

/// Every sample of a stored trace.
Trace decode_trace(const TraceHeader& header, const std::vector<std::string>& blocks,
                   const Scenario* scenario);

}  // namespace smcsim::server
