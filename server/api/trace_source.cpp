#include "api/trace_source.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>

#include <nlohmann/json.hpp>

#include "api/api_common.hpp"
#include "api/problem.hpp"
#include "build_info.hpp"
#include "jobs/desired_cache.hpp"
#include "jobs/job_spec.hpp"
#include "log.hpp"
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
  MemorySamples(std::shared_ptr<const Trace> trace, bool complete, TraceProvenance provenance)
      : trace_(std::move(trace)), complete_(complete), provenance_(std::move(provenance)) {}
  [[nodiscard]] std::int64_t samples() const override {
    return static_cast<std::int64_t>(trace_->size());
  }
  [[nodiscard]] bool complete() const override { return complete_; }
  bool next(std::vector<Sample>& out) override {
    out.clear();
    const std::size_t end =
        std::min(trace_->size(), at_ + static_cast<std::size_t>(kTraceBlockSamples));
    for (; at_ < end; ++at_) out.push_back(trace_->sample(at_));
    return !out.empty();
  }
  [[nodiscard]] const TraceProvenance& provenance() const override { return provenance_; }

 private:
  std::shared_ptr<const Trace> trace_;
  bool complete_;
  TraceProvenance provenance_;
  std::size_t at_ = 0;
};

std::string hex16(std::uint64_t v) {
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(v));
  return buffer;
}

}  // namespace

void TraceProvenance::merge(const TraceProvenance& other) {
  resimulated = resimulated || other.resimulated;
  differs = differs || other.differs;
  checksum = checksum * 0x100000001b3ULL ^ other.checksum;
  if (other.software) software = software ? *software + ", " + *other.software : *other.software;
}

void TraceProvenance::apply(Response& r) const {
  if (!resimulated) return;
  r.set_header("X-Trace-Resimulated", "true");
  if (software) r.set_header("X-Trace-Software", *software);
  if (!differs) return;
  r.set_header("X-Trace-Differs", "true");
  for (auto& [name, value] : r.headers) {
    if (lower(name) != "etag" || value.size() < 2 || value.back() != '"') continue;
    value = value.substr(0, value.size() - 1) + "-r" + hex16(checksum) + "\"";
  }
}

std::unique_ptr<SampleSource> stored_samples(JobStore& store, const JobRecord& job,
                                             const TraceInfo& info) {
  std::optional<Scenario> scenario;
  if (info.header.replayed) {
    scenario = parse_job_spec(nlohmann::json::parse(job.spec)).scenario;
  }
  return std::make_unique<StoredSamples>(store, info, std::move(scenario));
}

std::unique_ptr<SampleSource> memory_samples(std::shared_ptr<const Trace> trace, bool complete,
                                             TraceProvenance provenance) {
  return std::make_unique<MemorySamples>(std::move(trace), complete, std::move(provenance));
}

std::optional<bool> TraceVerdicts::get(const std::string& job_id) const {
  std::lock_guard lock(mutex_);
  const auto it = decodes_.find(job_id);
  if (it == decodes_.end()) return std::nullopt;
  return it->second;
}

void TraceVerdicts::put(const std::string& job_id, bool decodes) {
  std::lock_guard lock(mutex_);
  if (decodes_.size() >= kMaxEntries) decodes_.clear();
  decodes_[job_id] = decodes;
}

bool decodes_here(JobStore& store, const JobRecord& job, const TraceInfo& info,
                  TraceVerdicts& verdicts) {
  const std::string_view commit = software_commit();
  const bool this_build = job.software == software_version() && job.software_commit &&
                          *job.software_commit == commit && commit != "unknown" &&
                          !commit.ends_with("-dirty");
  if (this_build) return true;
  if (const std::optional<bool> known = verdicts.get(job.id)) return *known;
  bool decodes = true;
  try {
    const std::unique_ptr<SampleSource> source = stored_samples(store, job, info);
    std::vector<Sample> block;
    while (source->next(block)) {
    }
  } catch (const TraceCorrupt& e) {
    decodes = false;
    log_line("job " + job.id + ": its trace, stored by smcsim " + job.software.value_or("unknown") +
             (job.software_commit ? " (" + *job.software_commit + ")" : "") +
             ", does not decode in this build (" + e.what() + "): it is simulated again");
  }
  // A StoreError (the job deleted meanwhile) passes: the answer fails as on any deleted trace.
  verdicts.put(job.id, decodes);
  return decodes;
}

Resimulation resimulate(const JobRecord& job, const TraceInfo& info, DesiredCache* desired,
                        const std::string& why) {
  Resimulation out;
  out.complete = info.complete;
  Result result;
  try {
    const JobSpec spec = parse_job_spec(nlohmann::json::parse(job.spec));
    const std::shared_ptr<const DesiredPath> path =
        desired ? desired->get(spec.scenario) : nullptr;
    // A run stopped early (canceled) stored a prefix: the run again stops once it has that
    // many samples, not hours later at its end. The hook sees k / steps after step k's sample.
    ProgressHook enough;
    if (!info.complete) {
      const std::int64_t steps = spec.scenario.control_steps();
      const std::int64_t every = spec.scenario.simulation.record_every;
      const std::int64_t wanted = info.header.samples;
      enough = [steps, every, wanted](double done) {
        const std::int64_t k = std::llround(done * static_cast<double>(steps));
        return k / every + 1 < wanted;
      };
    }
    result = simulate(spec.scenario, enough, path.get());
  } catch (const std::exception& e) {
    log_line("job " + job.id + ": its trace " + why + " and could not be simulated again: " +
             e.what());
    throw ApiError(500, "",
                   "the trace of job " + job.id + " " + why +
                       " and this server could not simulate it again from its spec");
  }
  const auto stored = static_cast<std::size_t>(info.header.samples);
  if (result.trace.size() > stored) {
    // A canceled run stored the samples up to its stop; the run again may pass them by a
    // poll's worth of steps.
    Trace cut(stored);
    for (std::size_t j = 0; j < stored; ++j) cut.push_back(result.trace.sample(j));
    out.trace = std::move(cut);
  } else {
    out.trace = std::move(result.trace);
  }
  TraceProvenance& p = out.provenance;
  p.resimulated = true;
  // "0.1.0 (<commit>)": another commit of the same version may simulate differently too.
  const std::string version =
      std::string(software_version()) + " (" + std::string(software_commit()) + ")";
  const std::optional<std::string> stored_by =
      job.software
          ? std::optional<std::string>(
                *job.software + (job.software_commit ? " (" + *job.software_commit + ")" : ""))
          : std::nullopt;
  if (stored_by != version) {
    p.software = stored_by.value_or("unknown") + "; resimulated-by=" + version;
  }
  p.checksum = trace_checksum(out.trace);
  p.differs = out.trace.size() != stored || p.checksum != info.header.checksum;
  if (p.differs) {
    log_line("job " + job.id + ": its trace (which " + why + "), simulated again by smcsim " +
             version +
             ", differs from the one stored by " + stored_by.value_or("an unknown version") + " (" +
             std::to_string(out.trace.size()) + " samples, checksum " + hex16(p.checksum) +
             "; stored " + std::to_string(stored) + ", " + hex16(info.header.checksum) +
             "): served marked X-Trace-Differs");
  }
  return out;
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
