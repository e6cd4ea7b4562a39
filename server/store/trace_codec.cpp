#include "store/trace_codec.hpp"

#include <zstd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <memory>

namespace smcsim::server {
namespace {

// zstd's first fast level: once the residuals are shuffled the frames are mostly zero runs
// and noise, so the paper trace is 63,266 B at -1 against 62,810 B at 3 (and within 2 % up to
// 9), while level 3's larger match tables, which other work evicts between two jobs, cost about
// 0.4 ms of CPU per paper job end to end.
constexpr int kZstdLevel = -1;
constexpr char kMagic[4] = {'S', 'M', 'T', 'R'};
constexpr std::size_t kHeaderBytes = 4 + 1 + 1 + 2 + 8 + 8 + 4 + 8;
constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ULL;
constexpr std::uint64_t kFnvPrime = 0x100000001b3ULL;
// Every channel of a trace of `channels` channels.
constexpr std::uint32_t all_channels(std::size_t channels) { return (1U << channels) - 1; }
constexpr std::int64_t kMaxBlockSamples = 65536;
// Far above any trace a job can record (kMaxSamples) and low enough that blocks() cannot
// overflow: a damaged count is refused rather than wrapped.
constexpr std::int64_t kMaxStoredSamples = std::int64_t{1} << 40;

constexpr std::size_t index(Channel c) { return static_cast<std::size_t>(c); }
constexpr std::uint32_t bit(Channel c) { return 1U << index(c); }
constexpr std::uint32_t kStateChannels =
    bit(Channel::kQ1) | bit(Channel::kQ2) | bit(Channel::kDq1) | bit(Channel::kDq2);

std::uint64_t bits(double v) { return std::bit_cast<std::uint64_t>(v); }
// Residuals near zero either way become small unsigned numbers, so their high bytes are zero.
std::uint64_t zigzag(std::uint64_t d) {
  return (d << 1) ^ static_cast<std::uint64_t>(static_cast<std::int64_t>(d) >> 63);
}
std::uint64_t unzigzag(std::uint64_t z) { return (z >> 1) ^ (~(z & 1) + 1); }

void put(std::string& out, std::uint64_t v, int bytes) {
  for (int b = 0; b < bytes; ++b) out.push_back(static_cast<char>((v >> (8 * b)) & 0xff));
}
std::uint64_t get(std::string_view in, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int b = 0; b < bytes; ++b) {
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[at + static_cast<std::size_t>(b)]))
         << (8 * b);
  }
  return v;
}

std::vector<std::size_t> stored_channels(std::uint32_t mask) {
  std::vector<std::size_t> out;
  for (std::size_t c = 0; c < kChannelCount; ++c) {
    if (mask & (1U << c)) out.push_back(c);
  }
  return out;
}

struct CCtxFree {
  void operator()(ZSTD_CCtx* c) const { ZSTD_freeCCtx(c); }
};
struct DCtxFree {
  void operator()(ZSTD_DCtx* c) const { ZSTD_freeDCtx(c); }
};
// One context a thread: creating one costs more than compressing a small block.
ZSTD_CCtx* compressor() {
  thread_local std::unique_ptr<ZSTD_CCtx, CCtxFree> ctx(ZSTD_createCCtx());
  return ctx.get();
}
ZSTD_DCtx* decompressor() {
  thread_local std::unique_ptr<ZSTD_DCtx, DCtxFree> ctx(ZSTD_createDCtx());
  return ctx.get();
}

// The prediction of sample g's channel c, shared by encoder and decoder so that both compute
// the same bits: sample g's dq is known when q is predicted (state channels are coded dq
// first), and `previous`/`before` are samples g - 1 and g - 2 as decoded.
class Predictor {
 public:
  Predictor(const TraceReplay* replay, double control_period)
      : replay_(replay), ts_(control_period) {}

  // Called once per sample before its channels are predicted.
  void start(std::int64_t g, const Sample& previous) {
    g_ = g;
    if (replay_ != nullptr && g > 0) {
      dt_ = static_cast<double>(replay_->step_of(g) - replay_->step_of(g - 1)) * ts_;
      dq_ = replay_->predict_dq(previous, dt_);
    }
  }
  [[nodiscard]] double dq(std::size_t joint) const { return g_ == 0 ? 0.0 : dq_[static_cast<Eigen::Index>(joint)]; }
  [[nodiscard]] Eigen::Vector2d q(const Sample& previous, const Eigen::Vector2d& dq) const {
    if (g_ == 0) return Eigen::Vector2d::Zero();
    return TraceReplay::predict_q(previous, dq, dt_);
  }
  [[nodiscard]] double generic(std::size_t c, const Sample& previous, const Sample& before) const {
    if (g_ == 0) return 0.0;
    if (g_ == 1) return previous[c];
    return 2.0 * previous[c] - before[c];
  }

 private:
  const TraceReplay* replay_;
  double ts_;
  std::int64_t g_ = 0;
  double dt_ = 0.0;
  Eigen::Vector2d dq_ = Eigen::Vector2d::Zero();
};

// Over the trace's own channels only, so that a 17-channel trace's checksum is what it was
// before there were more.
std::uint64_t checksum_sample(std::uint64_t h, const Sample& sample, std::size_t channels) {
  for (std::size_t c = 0; c < channels; ++c) h = (h ^ bits(sample[c])) * kFnvPrime;
  return h;
}

// One zstd frame of a block's planes, sized exactly (the bound is 2.5 times the paper trace's
// frame, and a string keeps its capacity).
std::string compress_block(const std::vector<std::uint8_t>& planes) {
  thread_local std::vector<char> scratch;
  scratch.resize(ZSTD_compressBound(planes.size()));
  const std::size_t size = ZSTD_compressCCtx(compressor(), scratch.data(), scratch.size(),
                                             planes.data(), planes.size(), kZstdLevel);
  if (ZSTD_isError(size)) {
    throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(size));
  }
  return {scratch.data(), size};
}

void put_residual(std::vector<std::uint8_t>& planes, std::size_t slot, std::size_t m,
                  std::size_t j, double value, double predicted) {
  const std::uint64_t r = zigzag(bits(value) - bits(predicted));
  for (std::size_t b = 0; b < 8; ++b) {
    planes[(slot * 8 + b) * m + j] = static_cast<std::uint8_t>(r >> (8 * b));
  }
}

// The usual case in one pass: every sample is replayed, checked channel by channel against the
// trace, and its q and dq coded, with the same predictions and layout as the general loop of
// encode_trace(). False at the first channel the replay does not reproduce (`out` is then
// unspecified): the caller takes the general path. Measured on the paper trace, the two passes
// it replaces spent about a fifth of the encoder gathering and copying samples.
bool encode_state_only(const Trace& trace, const Scenario& scenario, const DesiredPath* desired,
                       EncodedTrace& out) {
  TraceReplay replay(scenario, desired);
  TraceHeader& h = out.header;
  h.stored = kStateChannels;
  std::array<const double*, kIdealChannelCount> column{};
  for (std::size_t c = 0; c < kIdealChannelCount; ++c) column[c] = trace.column(c).data();
  Predictor predict(&replay, scenario.simulation.control_period);
  std::uint64_t checksum = kFnvOffset;
  // Samples g and g - 1 as replayed, which the check makes equal to the trace's, alternating.
  std::array<Sample, 2> replayed{};
  // Every byte is written before it is compressed: kept per thread, never cleared.
  thread_local std::vector<std::uint8_t> planes;
  out.blocks.clear();
  for (std::int64_t first = 0; first < h.samples; first += h.block_samples) {
    const auto m = static_cast<std::size_t>(std::min(h.block_samples, h.samples - first));
    planes.resize(4 * 8 * m);
    for (std::size_t j = 0; j < m; ++j) {
      const auto g = static_cast<std::size_t>(first) + j;
      Sample& sample = replayed[g & 1];
      const Sample& previous = replayed[(g & 1) ^ 1];
      const Eigen::Vector2d q(column[index(Channel::kQ1)][g], column[index(Channel::kQ2)][g]);
      const Eigen::Vector2d dq(column[index(Channel::kDq1)][g], column[index(Channel::kDq2)][g]);
      sample = replay.next(q, dq);
      std::uint64_t differs = 0;
      for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
        differs |= bits(sample[c]) ^ bits(column[c][g]);
      }
      if (differs != 0) return false;
      checksum = checksum_sample(checksum, sample, kIdealChannelCount);
      // The decoder's predictions, from the same Predictor.
      predict.start(static_cast<std::int64_t>(g), previous);
      const Eigen::Vector2d q_predicted = predict.q(previous, dq);
      // Slots in channel order: q1, q2, dq1, dq2.
      put_residual(planes, 0, m, j, q[0], q_predicted[0]);
      put_residual(planes, 1, m, j, q[1], q_predicted[1]);
      put_residual(planes, 2, m, j, dq[0], predict.dq(0));
      put_residual(planes, 3, m, j, dq[1], predict.dq(1));
    }
    out.blocks.push_back(compress_block(planes));
  }
  h.checksum = checksum;
  return true;
}

}  // namespace

std::string TraceHeader::serialize() const {
  std::string out(kMagic, sizeof kMagic);
  put(out, kFormat, 1);
  put(out, replayed ? 1 : 0, 1);
  // 0 for 17, as every header wrote this field before traces had more channels.
  put(out, channels == kIdealChannelCount ? 0 : channels, 2);
  put(out, static_cast<std::uint64_t>(samples), 8);
  put(out, static_cast<std::uint64_t>(block_samples), 8);
  put(out, stored, 4);
  put(out, checksum, 8);
  return out;
}

TraceHeader TraceHeader::parse(std::string_view bytes) {
  if (bytes.size() != kHeaderBytes || bytes.substr(0, 4) != std::string_view(kMagic, 4)) {
    throw TraceCorrupt("not a stored trace header");
  }
  if (get(bytes, 4, 1) != kFormat) {
    throw TraceCorrupt("trace format " + std::to_string(get(bytes, 4, 1)) + " is not known");
  }
  TraceHeader h;
  h.replayed = get(bytes, 5, 1) != 0;
  const std::uint64_t channels = get(bytes, 6, 2);
  h.channels = channels == 0 ? kIdealChannelCount : static_cast<std::size_t>(channels);
  h.samples = static_cast<std::int64_t>(get(bytes, 8, 8));
  h.block_samples = static_cast<std::int64_t>(get(bytes, 16, 8));
  h.stored = static_cast<std::uint32_t>(get(bytes, 24, 4));
  h.checksum = get(bytes, 28, 8);
  // Bounded so that a damaged header cannot make a decoder allocate more than a few MB a block.
  if (h.samples < 0 || h.samples > kMaxStoredSamples || h.block_samples < 1 ||
      h.block_samples > kMaxBlockSamples ||
      (h.channels != kIdealChannelCount && h.channels != kChannelCount) ||
      (h.stored & ~all_channels(h.channels)) != 0 ||
      (!h.replayed && h.stored != all_channels(h.channels)) ||
      (h.replayed && (h.channels != kIdealChannelCount ||
                      (h.stored & kStateChannels) != kStateChannels))) {
    throw TraceCorrupt("inconsistent stored trace header");
  }
  return h;
}

std::size_t EncodedTrace::bytes() const {
  std::size_t n = kHeaderBytes;
  for (const std::string& b : blocks) n += b.size();
  return n;
}

EncodedTrace encode_trace(const Trace& trace, const Scenario* scenario,
                          const DesiredPath* desired) {
  EncodedTrace out;
  TraceHeader& h = out.header;
  h.samples = static_cast<std::int64_t>(trace.size());
  h.channels = trace.channel_count();
  // The replay recomputes a sample from the true state, which a measured or actuated run's
  // controller never saw: such a trace is stored whole.
  if (h.channels != kIdealChannelCount) scenario = nullptr;
  h.replayed = scenario != nullptr;
  h.stored = all_channels(h.channels);
  if (scenario != nullptr && encode_state_only(trace, *scenario, desired, out)) return out;
  std::optional<TraceReplay> replay;
  if (scenario != nullptr) {
    // Store q and dq, and whatever the replay does not reproduce bit for bit.
    out.blocks.clear();
    replay.emplace(*scenario, desired);
    h.stored = kStateChannels;
    for (std::size_t j = 0; j < trace.size(); ++j) {
      const Sample again = replay->next({trace[Channel::kQ1][j], trace[Channel::kQ2][j]},
                                        {trace[Channel::kDq1][j], trace[Channel::kDq2][j]});
      for (std::size_t c = 0; c < kIdealChannelCount; ++c) {
        if (bits(again[c]) != bits(trace.column(c)[j])) h.stored |= 1U << c;
      }
    }
  }
  const std::vector<std::size_t> channels = stored_channels(h.stored);
  Predictor predict(replay ? &*replay : nullptr,
                    scenario ? scenario->simulation.control_period : 0.0);
  std::uint64_t checksum = kFnvOffset;
  Sample previous{}, before{};
  std::vector<std::uint8_t> planes;
  for (std::int64_t first = 0; first < h.samples; first += h.block_samples) {
    const auto m = static_cast<std::size_t>(std::min(h.block_samples, h.samples - first));
    planes.assign(channels.size() * 8 * m, 0);
    for (std::size_t j = 0; j < m; ++j) {
      const std::int64_t g = first + static_cast<std::int64_t>(j);
      const Sample sample = trace.sample(static_cast<std::size_t>(g));
      checksum = checksum_sample(checksum, sample, h.channels);
      predict.start(g, previous);
      const Eigen::Vector2d q_predicted =
          h.replayed ? predict.q(previous, {sample[index(Channel::kDq1)],
                                            sample[index(Channel::kDq2)]})
                     : Eigen::Vector2d::Zero();
      for (std::size_t i = 0; i < channels.size(); ++i) {
        const std::size_t c = channels[i];
        double p = 0.0;
        if (h.replayed && c == index(Channel::kDq1)) p = predict.dq(0);
        else if (h.replayed && c == index(Channel::kDq2)) p = predict.dq(1);
        else if (h.replayed && c == index(Channel::kQ1)) p = q_predicted[0];
        else if (h.replayed && c == index(Channel::kQ2)) p = q_predicted[1];
        else p = predict.generic(c, previous, before);
        put_residual(planes, i, m, j, sample[c], p);
      }
      before = previous;
      previous = sample;
    }
    out.blocks.push_back(compress_block(planes));
  }
  h.checksum = checksum;
  return out;
}

std::uint64_t trace_checksum(const Trace& trace) {
  TraceChecksum checksum(trace.channel_count());
  for (std::size_t j = 0; j < trace.size(); ++j) checksum.add(trace.sample(j));
  return checksum.value();
}

void TraceChecksum::add(const Sample& sample) {
  static_assert(kFnvOffset == 0xcbf29ce484222325ULL);
  h_ = checksum_sample(h_, sample, channels_);
}

TraceDecoder::TraceDecoder(const TraceHeader& header, const Scenario* scenario)
    : header_(header), scenario_(scenario), checksum_(kFnvOffset) {
  if (header_.replayed) {
    if (scenario_ == nullptr) {
      throw std::invalid_argument("TraceDecoder: this trace needs its job's scenario");
    }
    replay_.emplace(*scenario_);
  }
}

void TraceDecoder::next_block(std::string_view data, std::vector<Sample>& out) {
  if (done()) throw TraceCorrupt("a block past the end of the trace");
  const std::int64_t first = block_ * header_.block_samples;
  const auto m = static_cast<std::size_t>(std::min(header_.block_samples, header_.samples - first));
  const std::vector<std::size_t> channels = stored_channels(header_.stored);
  const std::size_t expected = channels.size() * 8 * m;
  const unsigned long long content = ZSTD_getFrameContentSize(data.data(), data.size());
  if (content != expected) {
    throw TraceCorrupt("trace block " + std::to_string(block_) + " has the wrong size");
  }
  buffer_.resize(expected);
  const std::size_t size =
      ZSTD_decompressDCtx(decompressor(), buffer_.data(), expected, data.data(), data.size());
  if (ZSTD_isError(size) || size != expected) {
    throw TraceCorrupt("trace block " + std::to_string(block_) + " does not decompress");
  }
  Predictor predict(replay_ ? &*replay_ : nullptr,
                    scenario_ ? scenario_->simulation.control_period : 0.0);
  const auto residual = [&](std::size_t i, std::size_t j) {
    std::uint64_t z = 0;
    for (std::size_t b = 0; b < 8; ++b) {
      z |= static_cast<std::uint64_t>(buffer_[(i * 8 + b) * m + j]) << (8 * b);
    }
    return unzigzag(z);
  };
  const auto value = [&](std::size_t i, std::size_t j, double p) {
    return std::bit_cast<double>(residual(i, j) + bits(p));
  };
  // Position of each channel among the stored ones.
  std::array<std::size_t, kChannelCount> slot{};
  for (std::size_t i = 0; i < channels.size(); ++i) slot[channels[i]] = i;
  out.resize(m);
  for (std::size_t j = 0; j < m; ++j) {
    const std::int64_t g = first + static_cast<std::int64_t>(j);
    predict.start(g, previous_);
    Sample sample{};
    if (header_.replayed) {
      const Eigen::Vector2d dq(value(slot[index(Channel::kDq1)], j, predict.dq(0)),
                               value(slot[index(Channel::kDq2)], j, predict.dq(1)));
      const Eigen::Vector2d q_predicted = predict.q(previous_, dq);
      const Eigen::Vector2d q(value(slot[index(Channel::kQ1)], j, q_predicted[0]),
                              value(slot[index(Channel::kQ2)], j, q_predicted[1]));
      sample = replay_->next(q, dq);
      for (std::size_t i = 0; i < channels.size(); ++i) {
        const std::size_t c = channels[i];
        if ((1U << c) & kStateChannels) continue;
        sample[c] = value(i, j, predict.generic(c, previous_, before_previous_));
      }
    } else {
      for (std::size_t i = 0; i < channels.size(); ++i) {
        const std::size_t c = channels[i];
        sample[c] = value(i, j, predict.generic(c, previous_, before_previous_));
      }
    }
    checksum_ = checksum_sample(checksum_, sample, header_.channels);
    out[j] = sample;
    before_previous_ = previous_;
    previous_ = sample;
  }
  ++block_;
  if (done() && checksum_ != header_.checksum) {
    throw TraceCorrupt(
        "the decoded trace differs from the one stored (checksum): the core that recomputes its "
        "channels is not the one that simulated it");
  }
}

Trace decode_trace(const TraceHeader& header, const std::vector<std::string>& blocks,
                   const Scenario* scenario) {
  if (static_cast<std::int64_t>(blocks.size()) != header.blocks()) {
    throw TraceCorrupt("a stored trace is missing blocks");
  }
  TraceDecoder decoder(header, scenario);
  Trace trace(static_cast<std::size_t>(header.samples), header.channels);
  std::vector<Sample> samples;
  for (const std::string& block : blocks) {
    decoder.next_block(block, samples);
    for (const Sample& s : samples) trace.push_back(s);
  }
  return trace;
}

}  // namespace smcsim::server
