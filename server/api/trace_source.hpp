#pragma once
// The samples of one run's trace, read in order a block at a time, so that answering with a
// trace of a million samples holds one block (about 1 MB), not the trace.

#include <cstdint>
#include <memory>
#include <vector>

#include "smcsim/simulator.hpp"
#include "smcsim/trace.hpp"
#include "store/job_store.hpp"

namespace smcsim::server {

class SampleSource {
 public:
  virtual ~SampleSource() = default;
  /// Samples the source holds in all.
  [[nodiscard]] virtual std::int64_t samples() const = 0;
  /// false when the run stopped early (diverged, canceled): the samples up to there.
  [[nodiscard]] virtual bool complete() const = 0;
  /// The next block of samples into `out` (replaced); false, with `out` empty, at the end.
  /// Throws TraceCorrupt or StoreError (the job was deleted meanwhile).
  virtual bool next(std::vector<Sample>& out) = 0;
};

/// The stored trace of `job` (whose spec gives the scenario its channels are recomputed
/// with); nullptr when the job has none.
std::unique_ptr<SampleSource> stored_samples(JobStore& store, const JobRecord& job);

/// A trace in memory (a sweep point simulated again), in blocks of kTraceBlockSamples; several
/// passes share it.
std::unique_ptr<SampleSource> memory_samples(std::shared_ptr<const Trace> trace,
                                             bool complete = true);

/// Every sample of a source.
Trace read_all(SampleSource& source);

}  // namespace smcsim::server
