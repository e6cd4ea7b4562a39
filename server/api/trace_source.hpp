#pragma once
// The samples of one run's trace, read in order a block at a time, so that answering with a
// trace of a million samples holds one block (about 1 MB), not the trace.

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "api/http_types.hpp"
#include "smcsim/simulator.hpp"
#include "smcsim/trace.hpp"
#include "store/store.hpp"

namespace smcsim::server {

class DesiredCache;

/// Where the samples of an answer come from when they are not the stored ones: a job whose
/// trace --trace-retention evicted, simulated again. Default: the stored trace (or a sweep
/// point, which never had one), nothing to say.
struct TraceProvenance {
  bool resimulated = false;
  /// "<version (commit) that simulated the job, or unknown>; resimulated-by=<this version
  /// (commit)>", when the two differ (the commit is left out for jobs stored before schema 5).
  std::optional<std::string> software;
  /// The re-simulation is not bit for bit the trace first stored (checksum or length differ).
  bool differs = false;
  std::uint64_t checksum = 0;  ///< of the re-simulated samples (TraceHeader::checksum)

  /// With another run's (a comparison plot): resimulated or differs if either is; the software
  /// notes listed, comma-separated.
  void merge(const TraceProvenance& other);
  /// X-Trace-Resimulated: true, X-Trace-Software and X-Trace-Differs: true as they apply. A
  /// trace that differs gets an ETag of its own (the tag set before, plus its checksum), so
  /// that it never validates, nor is validated by, a cached copy of the original.
  void apply(Response& r) const;
};

class SampleSource {
 public:
  virtual ~SampleSource() = default;
  /// Samples the source holds in all.
  [[nodiscard]] virtual std::int64_t samples() const = 0;
  /// Channels of each sample: kIdealChannelCount, or kChannelCount for a run with an actuator
  /// or sensor section (the rest of a Sample is 0).
  [[nodiscard]] virtual std::size_t channel_count() const = 0;
  /// false when the run stopped early (diverged, canceled): the samples up to there.
  [[nodiscard]] virtual bool complete() const = 0;
  /// The next block of samples into `out` (replaced); false, with `out` empty, at the end.
  /// Throws TraceCorrupt or StoreError (the job was deleted meanwhile).
  virtual bool next(std::vector<Sample>& out) = 0;
  /// Where the samples come from; the answer carries it in its headers.
  [[nodiscard]] virtual const TraceProvenance& provenance() const {
    static const TraceProvenance kStored;
    return kStored;
  }
};

/// The stored trace of `job`, described by `info` (Store::trace_info, not evicted), whose
/// spec gives the scenario its channels are recomputed with.
std::unique_ptr<SampleSource> stored_samples(Store& store, const JobRecord& job,
                                             const TraceInfo& info);

/// A trace in memory (a sweep point or an evicted trace simulated again), in blocks of
/// kTraceBlockSamples; several passes share it.
std::unique_ptr<SampleSource> memory_samples(std::shared_ptr<const Trace> trace,
                                             bool complete = true,
                                             TraceProvenance provenance = {});

/// Every sample of a source.
Trace read_all(SampleSource& source);

/// Which stored traces decode in this build, as far as checked. A stored trace holds q and dq
/// as differences to a prediction and recomputes the other channels (trace_replay.hpp): a
/// build whose prediction, control law, desired path or kinematics round differently decodes
/// another build's trace to other doubles, which its checksum catches only at the last block,
/// after a streamed answer has begun. So a trace stored by another build (or an unknown or
/// uncommitted one) is decoded once, whole, before it is served, and the verdict kept here.
/// Thread-safe; bounded (forgets everything past kMaxEntries, and checks again).
class TraceVerdicts {
 public:
  static constexpr std::size_t kMaxEntries = 100000;
  [[nodiscard]] std::optional<bool> get(const std::string& job_id) const;
  void put(const std::string& job_id, bool decodes);

 private:
  mutable std::mutex mutex_;
  std::unordered_map<std::string, bool> decodes_;
};

/// Whether `job`'s stored trace (`info`, not evicted) decodes in this build to the samples it
/// was stored with: true without a look when this very commit stored it (its encoder checked
/// its own replay); otherwise decoded block by block (one block in memory) against its
/// checksum, once per job (`verdicts`). A trace that does not is logged.
bool decodes_here(Store& store, const JobRecord& job, const TraceInfo& info,
                  TraceVerdicts& verdicts);

/// A job whose stored trace was evicted (or does not decode here), simulated again.
struct Resimulation {
  Trace trace;  ///< as many samples as were stored (a canceled run's are a prefix of the run)
  bool complete = true;  ///< as stored
  TraceProvenance provenance;
};

/// Simulates `job` again from its spec (with the path of `desired` when given, as its first
/// run did) and checks the samples against the checksum and length in `info`, the job's
/// stored trace; a difference is logged and marked in the provenance. `why` completes "the
/// trace of job X ..." in messages ("was evicted (--trace-retention)"). Throws ApiError (500)
/// when the spec no longer simulates.
Resimulation resimulate(const JobRecord& job, const TraceInfo& info, DesiredCache* desired,
                        const std::string& why);

/// Above this many samples (about 2.7 MB in memory), a trace simulated again is not held whole
/// but streamed as it runs (StreamedResimulation): sixteen answers in parallel stay within the
/// bound of stored traces' streaming.
inline constexpr std::int64_t kHeldResimulationSamples = 20000;

struct RerunInput;

/// A job simulated again without holding its trace: checked once, as resimulate() checks, in
/// a first run that keeps only the checksum; then every pass (open()) runs the simulation
/// from the start with one block in memory. Costs a run per pass: for traces above
/// kHeldResimulationSamples, where holding them is the greater risk. Its runs compute their
/// desired states as they go (bit for bit those of a DesiredPath) rather than share one
/// through the DesiredCache: the path of a 1e6-sample run is 64 MB, and cached it was all but
/// 8 MiB of what serving such a run again cost (measured: +64 MiB for one download, +3 now).
struct StreamedResimulation {
  std::shared_ptr<const RerunInput> input;
  std::int64_t samples = 0;  ///< what the run gives, at most the stored count
  bool complete = true;      ///< as stored
  TraceProvenance provenance;
  /// A new pass over the samples.
  [[nodiscard]] std::unique_ptr<SampleSource> open() const;
};

/// A run whose samples are its scenario's sample_count() (a succeeded sweep point), simulated
/// again on every pass with one block in memory, nothing to check it against. A pass whose run
/// ends early (it diverged, this time) throws StoreError: the answer aborts rather than end
/// short of the count it declared.
StreamedResimulation streamed_run(const Scenario& scenario);

/// resimulate() for StreamedResimulation; the same checks, messages and errors.
StreamedResimulation resimulate_streamed(const JobRecord& job, const TraceInfo& info,
                                         const std::string& why);

}  // namespace smcsim::server
