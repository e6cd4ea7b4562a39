#include "api/trace_source.hpp"

#include <algorithm>
#include <optional>

#include <nlohmann/json.hpp>

#include "jobs/job_spec.hpp"
#include "store/trace_codec.hpp"

namespace smcsim::server {
namespace {

class StoredSamples final : public SampleSource {
 public:
  StoredSamples(JobStore& store, const TraceInfo& info, std::optional<Scenario> scenario)
      : store_(store),
        info_(info),
        scenario_(std::move(scenario)),
        decoder_(info.header, scenario_ ? &*scenario_ : nullptr) {}

  [[nodiscard]] std::int64_t samples() const override { return info_.header.samples; }
  [[nodiscard]] bool complete() const override { return info_.complete; }

  bool next(std::vector<Sample>& out) override {
    out.clear();
    if (decoder_.done()) return false;
    const std::optional<std::string> block =
        store_.trace_block(info_.job_seq, decoder_.next_block_index());
    if (!block) throw StoreError("the trace was deleted while it was read");
    decoder_.next_block(*block, out);
    return true;
  }

 private:
  JobStore& store_;
  TraceInfo info_;
  // Owned and never moved after construction: the decoder keeps a pointer to it.
  std::optional<Scenario> scenario_;
  TraceDecoder decoder_;
};

class MemorySamples final : public SampleSource {
 public:
  MemorySamples(std::shared_ptr<const Trace> trace, bool complete)
      : trace_(std::move(trace)), complete_(complete) {}
  [[nodiscard]] std::int64_t samples() const override {
    return static_cast<std::int64_t>(trace_->size());
  }
  [[nodiscard]] bool complete() const override { return complete_; }
  bool next(std::vector<Sample>& out) override {
    out.clear();
    const std::size_t end =
        std::min(trace_->size(), at_ + static_cast<std::size_t>(kTraceBlockSamples));
    for (; at_ < end; ++at_) {
      Sample s;
      for (std::size_t c = 0; c < kChannelCount; ++c) s[c] = trace_->column(c)[at_];
      out.push_back(s);
    }
    return !out.empty();
  }

 private:
  std::shared_ptr<const Trace> trace_;
  bool complete_;
  std::size_t at_ = 0;
};

}  // namespace

std::unique_ptr<SampleSource> stored_samples(JobStore& store, const JobRecord& job) {
  const std::optional<TraceInfo> info = store.trace_info(job.id);
  if (!info) return nullptr;
  std::optional<Scenario> scenario;
  if (info->header.replayed) {
    scenario = parse_job_spec(nlohmann::json::parse(job.spec)).scenario;
  }
  return std::make_unique<StoredSamples>(store, *info, std::move(scenario));
}

std::unique_ptr<SampleSource> memory_samples(std::shared_ptr<const Trace> trace,
                                             bool complete) {
  return std::make_unique<MemorySamples>(std::move(trace), complete);
}

Trace read_all(SampleSource& source) {
  Trace trace(static_cast<std::size_t>(source.samples()));
  std::vector<Sample> block;
  while (source.next(block)) {
    for (const Sample& s : block) trace.push_back(s);
  }
  return trace;
}

}  // namespace smcsim::server
