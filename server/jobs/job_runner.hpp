#pragma once
// The worker pool: exactly `workers` threads run simulations; HTTP threads only enqueue. The
// queue is the store's (Store::claim_jobs(), claim_points()), so any number of processes on one
// database share it; a watcher thread renews this process's leases, stops the work it holds
// when asked from any node, and wakes the workers when work may have come.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "jobs/change_feed.hpp"
#include "jobs/desired_cache.hpp"
#include "smcsim/simulator.hpp"
#include "store/store.hpp"

namespace smcsim::server {

class Metrics;
class BoundsCache;
struct SweepSpec;
struct JobSpec;
class StudyPlanner;

/// The key under which Store::claim_jobs() pairs two jobs (LoopShape::pairs_with()): nullopt
/// for a job that pairs with none (a disturbed one).
std::optional<std::string> shape_key(const smcsim::LoopShape& shape);

class JobRunner {
 public:
  /// Re-queues what a previous process left queued or running, then starts the threads.
  JobRunner(Store& store, Metrics& metrics, BoundsCache& bounds, int workers);
  ~JobRunner();  ///< stop(std::chrono::seconds(0))
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  /// The caller has stored a queued job (Store::insert(), which keeps --queue-limit): a worker
  /// wakes for it.
  void submit();

  enum class CancelResult { kCanceledQueued, kStopping, kNotActive };
  /// A queued job is canceled at once; a running one is asked to stop: within 100 ms here, and
  /// within the watcher's poll (200 ms) and 100 ms on another node.
  CancelResult cancel(const std::string& id);

  /// Room for a new sweep of `simulations` simulations, held from the admission check until
  /// submit_sweep(), so that concurrent POSTs cannot pass the bounds together.
  class SweepSlot {
   public:
    SweepSlot(SweepSlot&& other) noexcept
        : runner_(std::exchange(other.runner_, nullptr)), simulations_(other.simulations_) {}
    SweepSlot& operator=(SweepSlot&&) = delete;
    SweepSlot(const SweepSlot&) = delete;
    SweepSlot& operator=(const SweepSlot&) = delete;
    ~SweepSlot();

   private:
    friend class JobRunner;
    SweepSlot(JobRunner& runner, std::int64_t simulations)
        : runner_(&runner), simulations_(simulations) {}
    JobRunner* runner_;
    std::int64_t simulations_;
  };
  /// Admission of a sweep: nullopt (with `why` set) when `max_active` sweeps are active or the
  /// simulations still to run across sweeps would exceed `max_simulations`, counted in the
  /// store (every node's sweeps).
  [[nodiscard]] std::optional<SweepSlot> reserve_sweep(std::int64_t simulations,
                                                       std::size_t max_active,
                                                       std::int64_t max_simulations,
                                                       std::string& why);
  /// submit_sweep() in the place `slot` held.
  void submit_sweep(const std::string& id, SweepSlot slot);

  /// Adds a stored, active sweep. Its points run on the same threads, interleaved with single
  /// jobs: while both wait, the workers alternate between the job queue and the sweeps (and
  /// round-robin between sweeps), so a big sweep delays a single job by at most one pair of
  /// points (run_points()). Sweeps added on other nodes are found by the watcher.
  void submit_sweep(const std::string& id);
  /// Queued points are canceled at once; running ones (on any node) are asked to stop
  /// (kStopping).
  CancelResult cancel_sweep(const std::string& id);

  /// Fraction done of a job running in this process.
  std::optional<double> progress(const std::string& id) const;

  /// Jobs queued, on every node.
  [[nodiscard]] std::size_t queue_depth() const;
  /// The desired paths the workers share (thread-safe); a re-simulation of an evicted trace
  /// uses it too.
  [[nodiscard]] DesiredCache& desired() { return desired_; }
  /// Told of every change of a job or sweep the runner makes (claimed, each percent of a job's
  /// progress, a point claimed or finished, finished, canceled), after it is stored.
  [[nodiscard]] ChangeFeed& changes() { return changes_; }
  [[nodiscard]] bool workers_alive() const;

  /// Stops taking jobs; waits up to `grace` for running ones to finish, then stops them and
  /// puts them back to queued in the store; joins the threads. Idempotent.
  void stop(std::chrono::milliseconds grace);

 private:
  struct Running {
    explicit Running(std::int64_t claim) : attempt(claim) {}
    const std::int64_t attempt;  ///< the claim it runs under
    std::atomic<bool> cancel{false};
    std::atomic<bool> requeue{false};
    std::atomic<double> progress{0.0};
  };
  struct ActiveSweep {
    std::string id;
    std::shared_ptr<const SweepSpec> spec;
    int in_flight = 0;   ///< points running here now
    bool done = false;   ///< final in the store (finished or canceled): nothing more to start
    bool started = false;  ///< a point was claimed: the store marks the sweep running
    std::map<std::int64_t, std::shared_ptr<Running>> running;
    // One claim or plan of this sweep at a time in this process (next_points()).
    std::mutex claiming;
    // Optimize mode: the planner (kept between generations; behind when another node planned
    // the last ones, and then caught up from the store's evaluations) and the robust draws
    // every design is evaluated on.
    std::shared_ptr<StudyPlanner> planner;
    std::vector<nlohmann::json> draws;
  };
  struct PointTask {
    std::shared_ptr<ActiveSweep> sweep;
    PointRecord point;
    std::shared_ptr<Running> running;
  };
  struct JobTask {
    std::string id;
    std::shared_ptr<Running> running;
  };
  void work();
  // The watcher thread: leases, stop requests, reaping, and wake-ups (every 200 ms; at once on
  // the store's notification).
  void watch();
  // Under mutex_: the claims this process holds.
  [[nodiscard]] HeldWork held() const;
  // Under mutex_: how far each job this process runs has got (Store::publish_progress()).
  [[nodiscard]] std::vector<JobProgress> running_progress() const;
  // Under mutex_: asks the runs of `stop` to stop.
  void stop_runs(const HeldWork& stop);
  // Makes every active sweep, this process's and those the store has from other nodes, ready,
  // and the job queue worth a claim.
  void poll_work();
  // Runs claimed jobs (one or two: simulate_pair()) and stores each one's outcome.
  void run_jobs(const std::vector<JobTask>& tasks);
  // The outcome of a simulated job, its trace encoded into `encoded`; false when the job was
  // put back into the queue instead (a drain).
  bool complete_job(const std::string& id, const Running& running, const JobSpec& spec,
                    const DesiredPath* desired, const smcsim::Result& result, JobOutcome& outcome,
                    EncodedTrace& encoded);
  // store_.finish(), or, when that fails (a full disk), the job marked failed without its trace.
  // A result refused (the claim is no longer current) is counted and dropped.
  void store_outcome(const std::string& id, JobOutcome& outcome);
  // The next points (one, or two for simulate_pair()) of `sweep`, claimed and registered as in
  // flight; none when it has nothing to start here now. Plans a search's or a study's next
  // points when all before them are finished, and finishes a sweep whose points all are.
  // Takes mutex_ itself (not held by the caller), not across a store call.
  std::vector<PointTask> next_points(const std::shared_ptr<ActiveSweep>& sweep);
  // Appends a search's or a study's next points in the store (Store::plan_points()): kPlanned;
  // kDone when it has no more (the search found its value or left its range, the study spent
  // its budget or converged); kBusy when another node planned them first or it is not active.
  enum class PlanOutcome { kPlanned, kBusy, kDone };
  PlanOutcome plan(ActiveSweep& sweep);
  // Under mutex_: claimed points of `sweep` registered as in flight here (their leases renewed
  // by the watcher, a cancel reaching their runs).
  std::vector<PointTask> hold_points(const std::shared_ptr<ActiveSweep>& sweep,
                                     const std::vector<PointRecord>& claimed);
  // Under mutex_: how many points a worker that has just run some of `sweep` claims with their
  // results (Store::finish_and_claim_points()): 0 when a job or another sweep waits for a worker
  // (it then takes its turn, as before), the sweep is a search (one point at a time) or no
  // longer active, or the runner stops.
  int points_to_go_on_with(const ActiveSweep& sweep) const;
  // How many points one claim of `sweep` takes: two one-simulation points go together into
  // simulate_pair()'s two lanes; a robust design (it pairs its own samples) or a search point
  // alone.
  static int claim_limit(const ActiveSweep& sweep);
  // Simulates the points' runs two at a time and stores each point's result; with
  // `go_on` > 0, claims up to that many next points of the sweep in the same transaction and
  // returns them.
  std::vector<PointRecord> run_points(const std::vector<PointTask>& tasks, int go_on);
  // What a point stores from its runs' results (or `error`); nullopt when it was put back
  // into the queue instead (a drain).
  std::optional<PointResult> point_result(const PointTask& task, const std::vector<JobSpec>& jobs,
                                          const std::vector<std::optional<smcsim::Result>>& results,
                                          std::optional<std::string> error);
  // A sweep none of whose points is queued or running, on any node: its final state.
  void finish_sweep(ActiveSweep& sweep);
  void finish_search(ActiveSweep& sweep);
  void finish_study(ActiveSweep& sweep);
  // Under mutex_: the store's queue may hold a job now (a submit, a notification, a poll):
  // worth a worker's claim.
  void jobs_may_be_queued();
  // Under mutex_: drops a sweep that is final.
  void forget_sweep(const std::string& id);
  // Under mutex_: re-adds a sweep to ready_sweeps_ unless it is there already.
  void make_ready(const std::string& id);
  [[nodiscard]] bool idle() const;  // under mutex_

  Store& store_;
  Metrics& metrics_;
  BoundsCache& bounds_;
  DesiredCache desired_;  ///< the desired path a sweep's points share
  ChangeFeed changes_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::condition_variable watch_wake_;
  std::mutex admission_;  // one reserve_sweep() count at a time
  bool jobs_ready_ = true;        ///< the store's queue may hold a job: worth a claim
  std::uint64_t jobs_epoch_ = 0;  ///< counts the times jobs_ready_ was set
  bool notified_ = false;         ///< the store told of work from another process
  bool watch_stopping_ = false;
  std::map<std::string, std::shared_ptr<Running>> running_;
  std::map<std::string, std::shared_ptr<ActiveSweep>> sweeps_;
  std::deque<std::string> ready_sweeps_;  ///< sweeps that can start a point, round-robin
  std::size_t reserved_sweeps_ = 0;       // SweepSlots held, not yet submitted
  std::int64_t reserved_simulations_ = 0;
  bool sweep_turn_ = false;               ///< the next pick prefers a sweep point
  int points_in_flight_ = 0;
  bool stopping_ = false;
  std::atomic<int> alive_{0};
  std::vector<std::thread> threads_;
  std::thread watcher_;
};

}  // namespace smcsim::server
