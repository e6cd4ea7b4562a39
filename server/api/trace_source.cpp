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
  StoredSamples(Store& store, const TraceInfo& info, std::optional<Scenario> scenario)
      : store_(store),
        info_(info),
        scenario_(std::move(scenario)),
        decoder_(info.header, scenario_ ? &*scenario_ : nullptr) {}

  [[nodiscard]] std::int64_t samples() const override { return info_.header.samples; }
  [[nodiscard]] std::size_t channel_count() const override { return info_.header.channels; }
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
  Store& store_;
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
  [[nodiscard]] std::size_t channel_count() const override { return trace_->channel_count(); }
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

std::unique_ptr<SampleSource> stored_samples(Store& store, const JobRecord& job,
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

bool decodes_here(Store& store, const JobRecord& job, const TraceInfo& info,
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

struct RerunInput {
  Scenario scenario;
  std::shared_ptr<const DesiredPath> path;
  std::int64_t wanted = 0;  // samples stored: a canceled run stored a prefix of the run
};

namespace {

// The job's spec no longer parses or simulates here: logged, and a 500 for the answer.
[[noreturn]] void rerun_failed(const JobRecord& job, const std::string& why,
                               const std::exception& e) {
  log_line("job " + job.id + ": its trace " + why + " and could not be simulated again: " +
           e.what());
  throw ApiError(500, "",
                 "the trace of job " + job.id + " " + why +
                     " and this server could not simulate it again from its spec");
}

// The job's scenario and path, parsed once; ApiError (500) when its spec no longer parses.
std::shared_ptr<const RerunInput> rerun_input(const JobRecord& job, const TraceInfo& info,
                                              DesiredCache* desired, const std::string& why) {
  auto input = std::make_shared<RerunInput>();
  try {
    input->scenario = parse_job_spec(nlohmann::json::parse(job.spec)).scenario;
    input->scenario.validate();
    input->path = desired ? desired->get(input->scenario) : nullptr;
  } catch (const std::exception& e) {
    rerun_failed(job, why, e);
  }
  input->wanted = info.header.samples;
  return input;
}

// Runs `input` again, handing each block of samples to `take`, up to the stored count; the
// number of samples it gave. ApiError (500) as rerun_input().
template <class Take>
std::int64_t run_again(const RerunInput& input, const JobRecord& job, const std::string& why,
                       Take take) {
  try {
    Simulation run(input.scenario, input.path.get());
    std::vector<Sample> block;
    std::int64_t given = 0;
    bool more = true;
    while (more && given < input.wanted) {
      block.clear();
      more = run.advance(block, std::min(kTraceBlockSamples, input.wanted - given));
      given += static_cast<std::int64_t>(block.size());
      take(block);
    }
    return given;
  } catch (const std::exception& e) {
    rerun_failed(job, why, e);
  }
}

// Where the samples come from, and whether they are the stored ones (`given` samples with
// `checksum`); a difference is logged.
TraceProvenance rerun_provenance(const JobRecord& job, const TraceInfo& info, const std::string& why,
                                 std::int64_t given, std::uint64_t checksum) {
  TraceProvenance p;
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
  p.checksum = checksum;
  p.differs = given != info.header.samples || checksum != info.header.checksum;
  if (p.differs) {
    log_line("job " + job.id + ": its trace (which " + why + "), simulated again by smcsim " +
             version + ", differs from the one stored by " +
             stored_by.value_or("an unknown version") + " (" + std::to_string(given) +
             " samples, checksum " + hex16(checksum) + "; stored " +
             std::to_string(info.header.samples) + ", " + hex16(info.header.checksum) +
             "): served marked X-Trace-Differs");
  }
  return p;
}

// One pass of a StreamedResimulation: the run from the start, a block at a time.
class RerunSamples final : public SampleSource {
 public:
  RerunSamples(std::shared_ptr<const RerunInput> input, std::int64_t samples, bool complete,
               TraceProvenance provenance)
      : input_(std::move(input)),
        run_(input_->scenario, input_->path.get()),
        samples_(samples),
        complete_(complete),
        provenance_(std::move(provenance)) {}
  [[nodiscard]] std::int64_t samples() const override { return samples_; }
  [[nodiscard]] std::size_t channel_count() const override {
    return input_->scenario.channel_count();
  }
  [[nodiscard]] bool complete() const override { return complete_; }
  bool next(std::vector<Sample>& out) override {
    out.clear();
    if (given_ >= samples_) return false;
    run_.advance(out, std::min(kTraceBlockSamples, samples_ - given_));
    given_ += static_cast<std::int64_t>(out.size());
    if (out.empty() || (run_.ended() && given_ < samples_)) {
      throw StoreError("the run simulated again ended after " + std::to_string(given_) +
                       " samples, not the " + std::to_string(samples_) + " it gave before");
    }
    return true;
  }
  [[nodiscard]] const TraceProvenance& provenance() const override { return provenance_; }

 private:
  std::shared_ptr<const RerunInput> input_;  // before run_, which refers to its scenario
  Simulation run_;
  std::int64_t samples_;
  bool complete_;
  TraceProvenance provenance_;
  std::int64_t given_ = 0;
};

}  // namespace

Resimulation resimulate(const JobRecord& job, const TraceInfo& info, DesiredCache* desired,
                        const std::string& why) {
  const std::shared_ptr<const RerunInput> input = rerun_input(job, info, desired, why);
  Resimulation out;
  out.complete = info.complete;
  out.trace = Trace(static_cast<std::size_t>(input->wanted), input->scenario.channel_count());
  const std::int64_t given = run_again(*input, job, why, [&](const std::vector<Sample>& block) {
    for (const Sample& sample : block) out.trace.push_back(sample);
  });
  out.provenance = rerun_provenance(job, info, why, given, trace_checksum(out.trace));
  return out;
}

StreamedResimulation resimulate_streamed(const JobRecord& job, const TraceInfo& info,
                                         const std::string& why) {
  StreamedResimulation out;
  out.input = rerun_input(job, info, nullptr, why);
  out.complete = info.complete;
  TraceChecksum checksum(out.input->scenario.channel_count());
  out.samples = run_again(*out.input, job, why, [&](const std::vector<Sample>& block) {
    for (const Sample& sample : block) checksum.add(sample);
  });
  out.provenance = rerun_provenance(job, info, why, out.samples, checksum.value());
  return out;
}

StreamedResimulation streamed_run(const Scenario& scenario) {
  auto input = std::make_shared<RerunInput>();
  input->scenario = scenario;
  input->wanted = scenario.sample_count();
  StreamedResimulation out;
  out.input = std::move(input);
  out.samples = out.input->wanted;
  return out;
}

std::unique_ptr<SampleSource> StreamedResimulation::open() const {
  return std::make_unique<RerunSamples>(input, samples, complete, provenance);
}

Trace read_all(SampleSource& source) {
  Trace trace(static_cast<std::size_t>(source.samples()), source.channel_count());
  std::vector<Sample> block;
  while (source.next(block)) {
    for (const Sample& s : block) trace.push_back(s);
  }
  return trace;
}

}  // namespace smcsim::server
