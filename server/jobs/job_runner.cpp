#include "jobs/job_runner.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <exception>
#include <limits>

#include <nlohmann/json.hpp>

#include "api/problem.hpp"
#include "jobs/bounds_cache.hpp"
#include "jobs/job_spec.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "smcsim/bounds.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/simulator.hpp"
#include "sweeps/study.hpp"
#include "sweeps/sweep_spec.hpp"
#include "thread_priority.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

std::string problem_text(int status, const std::string& title, const std::string& detail) {
  return problem_json(status, title, detail).dump();
}

// The evaluations of a search so far, in order; nullopt once a point was canceled (the sweep
// was canceled).
std::optional<std::vector<SearchEvaluation>> search_evaluations(
    const std::vector<PointRecord>& points, const std::string& metric) {
  std::vector<SearchEvaluation> done;
  for (const PointRecord& p : points) {
    if (p.status == kCanceled) return std::nullopt;
    SearchEvaluation e;
    e.value = json::parse(p.values).at(0).get<double>();
    if (p.status == kSucceeded && p.metrics) {
      // A metric stored before it existed is missing: no value, like a failed point.
      const json m = json::parse(*p.metrics);
      if (const auto it = m.find(metric); it != m.end() && it->is_number()) {
        e.metric = it->get<double>();
      }
    }
    done.push_back(e);
  }
  return done;
}

// A study's evaluations from point `from` on, in order, while they are all finished; nullopt
// once a point was canceled (the study was canceled).
std::optional<std::vector<DesignEvaluation>> study_evaluations(
    const std::vector<PointRecord>& points, std::size_t from) {
  std::vector<DesignEvaluation> done;
  for (std::size_t i = from; i < points.size(); ++i) {
    const PointRecord& p = points[i];
    if (p.status == kCanceled) return std::nullopt;
    if (p.status != kSucceeded && p.status != kFailed) break;
    done.push_back(design_evaluation(p.values, p.status == kSucceeded ? p.metrics : std::nullopt));
  }
  return done;
}

// Whether every point is finished (none queued or running): a search or a study plans its next
// points only then.
bool all_finished(const std::vector<PointRecord>& points) {
  return std::all_of(points.begin(), points.end(), [](const PointRecord& p) {
    return p.status != kQueued && p.status != kRunning;
  });
}

// How often the watcher looks for stop requests (cancels from any node): a job canceled on
// another node stops within this and the run's own check (100 ms).
constexpr auto kWatchTick = std::chrono::milliseconds(200);
// The fallback for notifications (not replayed, and none on a store only this process writes):
// how often the watcher makes the queue and every active sweep worth a claim.
constexpr auto kPollEvery = std::chrono::milliseconds(1'000);
// How often the progress of this node's running jobs is published for the other nodes' GETs
// and event streams (Store::publish_progress): they show it this much late at most, plus
// their own re-read.
constexpr auto kPublishProgressEvery = std::chrono::milliseconds(400);

}  // namespace

std::optional<std::string> shape_key(const LoopShape& shape) {
  if (shape.disturbed) return std::nullopt;
  // Exact: two periods pair only when equal (LoopShape::pairs_with), so the key is the bits;
  // a lagged run pairs with lagged runs only.
  char text[64];
  std::snprintf(text, sizeof text, "%a/%d%s", shape.control_period, shape.substeps,
                shape.lagged ? "/lag" : "");
  return std::string(text);
}

JobRunner::JobRunner(Store& store, Metrics& metrics, BoundsCache& bounds, int workers)
    : store_(store), metrics_(metrics), bounds_(bounds) {
  if (const std::int64_t n = store_.recover(); n > 0) {
    log_line("recovered " + std::to_string(n) + " jobs left running");
  }
  const std::vector<std::string> sweeps = store_.recover_sweeps();
  for (const std::string& id : sweeps) submit_sweep(id);
  if (!sweeps.empty()) log_line("recovered " + std::to_string(sweeps.size()) + " active sweeps");
  store_.subscribe(
      [this] {
        {
          std::lock_guard lock(mutex_);
          notified_ = true;
          // Most notifications are a queued job: an idle worker claims at once, while the
          // watcher looks for sweeps.
          jobs_may_be_queued();
        }
        wake_.notify_one();
        watch_wake_.notify_one();
      },
      // A job or sweep stored by another node (or this one: its waiters look once more).
      [this](const std::string& id) { changes_.notify(id); });
  // Counted before they start, so /readyz right after start-up does not race the threads.
  alive_ = workers;
  for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { work(); });
  watcher_ = std::thread([this] { watch(); });
}

JobRunner::~JobRunner() {
  stop(std::chrono::milliseconds(0));
}

void JobRunner::jobs_may_be_queued() {
  jobs_ready_ = true;
  ++jobs_epoch_;
}

void JobRunner::submit() {
  {
    std::lock_guard lock(mutex_);
    jobs_may_be_queued();
  }
  wake_.notify_one();
}

JobRunner::CancelResult JobRunner::cancel(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    if (const auto it = running_.find(id); it != running_.end()) {
      it->second->cancel = true;
      return CancelResult::kStopping;
    }
  }
  // In the store: a job is either claimed or canceled, never both, whichever node claims it.
  if (store_.cancel_queued(id, now_rfc3339())) {
    changes_.notify(id);
    return CancelResult::kCanceledQueued;
  }
  // Running on another node, or claimed here since the look above: its node's watcher sees
  // the request.
  if (store_.request_cancel(id)) {
    {
      std::lock_guard lock(mutex_);
      notified_ = true;
    }
    watch_wake_.notify_one();
    return CancelResult::kStopping;
  }
  return CancelResult::kNotActive;
}

JobRunner::SweepSlot::~SweepSlot() {
  if (runner_ == nullptr) return;
  std::lock_guard lock(runner_->mutex_);
  --runner_->reserved_sweeps_;
  runner_->reserved_simulations_ -= simulations_;
}

std::optional<JobRunner::SweepSlot> JobRunner::reserve_sweep(std::int64_t simulations,
                                                             std::size_t max_active,
                                                             std::int64_t max_simulations,
                                                             std::string& why) {
  std::lock_guard admission(admission_);
  // This node's reservations first, then the store's active sweeps (on every node) and the
  // simulations each has still to run from its stored point counts: in this order a sweep
  // submitted between the reads is counted once or twice, never missed: its insert committed
  // before it gave back its reservation.
  std::size_t reserved_sweeps = 0;
  std::int64_t queued = 0;
  {
    std::lock_guard lock(mutex_);
    reserved_sweeps = reserved_sweeps_;
    queued = reserved_simulations_;
  }
  const std::vector<std::string> active = store_.active_sweeps();
  if (active.size() + reserved_sweeps >= max_active) {
    why = std::to_string(active.size() + reserved_sweeps) + " sweeps are active, the limit (" +
          "--max-active-sweeps) is " + std::to_string(max_active);
    return std::nullopt;
  }
  for (const std::string& id : active) {
    // A sweep another node added is taken on here as the watcher would (its spec parsed once).
    submit_sweep(id);
    std::shared_ptr<const SweepSpec> spec;
    {
      std::lock_guard lock(mutex_);
      if (const auto it = sweeps_.find(id); it != sweeps_.end()) spec = it->second->spec;
    }
    if (!spec) continue;  // finished meanwhile, or its stored spec unreadable (failed)
    const std::map<std::string, std::int64_t> counts = store_.point_counts(id);
    const std::int64_t finished = counts.at(kSucceeded) + counts.at(kFailed) + counts.at(kCanceled);
    queued += std::max<std::int64_t>(0, spec->total_points() - finished) *
              spec->simulations_per_point();
  }
  if (queued + simulations > max_simulations) {
    why = "this sweep's " + std::to_string(simulations) + " simulations and the " +
          std::to_string(queued) + " still to run in active sweeps exceed the limit (" +
          "--max-queued-simulations) of " + std::to_string(max_simulations);
    return std::nullopt;
  }
  std::lock_guard lock(mutex_);
  ++reserved_sweeps_;
  reserved_simulations_ += simulations;
  return SweepSlot(*this, simulations);
}

void JobRunner::submit_sweep(const std::string& id, SweepSlot slot) {
  submit_sweep(id);
  std::lock_guard lock(mutex_);
  --reserved_sweeps_;
  reserved_simulations_ -= slot.simulations_;
  slot.runner_ = nullptr;
}

void JobRunner::make_ready(const std::string& id) {
  if (std::find(ready_sweeps_.begin(), ready_sweeps_.end(), id) == ready_sweeps_.end()) {
    ready_sweeps_.push_back(id);
  }
  wake_.notify_one();
}

void JobRunner::forget_sweep(const std::string& id) {
  if (const auto it = sweeps_.find(id); it != sweeps_.end()) {
    it->second->done = true;
    if (it->second->in_flight == 0) sweeps_.erase(it);
  }
  std::erase(ready_sweeps_, id);
}

void JobRunner::submit_sweep(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    if (sweeps_.contains(id)) return;  // known already (recovered, or found by the watcher)
  }
  const std::optional<SweepRecord> record = store_.find_sweep(id);
  if (!record || (record->status != kQueued && record->status != kRunning)) return;
  auto sweep = std::make_shared<ActiveSweep>();
  sweep->id = id;
  sweep->started = record->status == kRunning;
  try {
    sweep->spec = std::make_shared<const SweepSpec>(parse_sweep_spec_text(record->spec, false));
    if (sweep->spec->mode == SweepMode::kOptimize) {
      sweep->planner = std::make_shared<StudyPlanner>(sweep->spec);
      sweep->draws = robust_draws(*sweep->spec);
    }
  } catch (const std::exception& e) {
    log_line("sweep " + id + ": stored spec unreadable: " + e.what());
    store_.finish_sweep(id, kFailed, now_rfc3339(), std::nullopt,
                        problem_text(500, "", "the stored sweep specification could not be read"));
    return;
  }
  {
    std::lock_guard lock(mutex_);
    if (!sweeps_.emplace(id, sweep).second) return;  // added meanwhile
    ready_sweeps_.push_back(id);
  }
  wake_.notify_all();
}

JobRunner::CancelResult JobRunner::cancel_sweep(const std::string& id) {
  if (!store_.cancel_sweep(id, now_rfc3339())) return CancelResult::kNotActive;
  changes_.notify(id);
  {
    std::lock_guard lock(mutex_);
    if (const auto it = sweeps_.find(id); it != sweeps_.end()) {
      for (auto& [n, running] : it->second->running) running->cancel = true;
    }
    forget_sweep(id);
    notified_ = true;  // other nodes' points: their watchers see the sweep canceled
  }
  watch_wake_.notify_one();
  // Points still running, on this node or another, stop within a watcher tick.
  return store_.point_counts(id).at(kRunning) > 0 ? CancelResult::kStopping
                                                   : CancelResult::kCanceledQueued;
}

std::optional<double> JobRunner::progress(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = running_.find(id);
  if (it == running_.end()) return std::nullopt;
  return it->second->progress.load();
}

std::size_t JobRunner::queue_depth() const {
  return static_cast<std::size_t>(std::max<std::int64_t>(0, store_.count_queued()));
}

bool JobRunner::workers_alive() const {
  std::lock_guard lock(mutex_);
  return !stopping_ && alive_.load() == static_cast<int>(threads_.size());
}

void JobRunner::stop(std::chrono::milliseconds grace) {
  std::unique_lock lock(mutex_);
  if (threads_.empty() && !watcher_.joinable()) return;
  stopping_ = true;
  wake_.notify_all();
  if (!idle_.wait_for(lock, grace, [this] { return idle(); })) {
    log_line("drain: " + std::to_string(running_.size()) + " running jobs and " +
             std::to_string(points_in_flight_) +
             " sweep points did not finish in time, re-queuing them");
    for (auto& [id, running] : running_) running->requeue = true;
    for (auto& [id, sweep] : sweeps_) {
      for (auto& [n, running] : sweep->running) running->requeue = true;
    }
  }
  std::vector<std::thread> threads = std::move(threads_);
  threads_.clear();
  lock.unlock();
  for (std::thread& t : threads) t.join();
  // The watcher renewed the leases until the last run was stored or re-queued.
  store_.subscribe(nullptr, nullptr);
  lock.lock();
  watch_stopping_ = true;
  lock.unlock();
  watch_wake_.notify_all();
  if (watcher_.joinable()) watcher_.join();
}

bool JobRunner::idle() const {
  return running_.empty() && points_in_flight_ == 0;
}

HeldWork JobRunner::held() const {
  HeldWork held;
  for (const auto& [id, running] : running_) held.jobs.push_back({id, running->attempt});
  for (const auto& [id, sweep] : sweeps_) {
    for (const auto& [n, running] : sweep->running) {
      held.points.push_back({id, n, running->attempt});
    }
  }
  return held;
}

std::vector<JobProgress> JobRunner::running_progress() const {
  std::vector<JobProgress> out;
  for (const auto& [id, running] : running_) {
    out.push_back({{id, running->attempt}, running->progress.load()});
  }
  return out;
}

void JobRunner::stop_runs(const HeldWork& stop) {
  for (const JobClaim& job : stop.jobs) {
    if (const auto it = running_.find(job.id);
        it != running_.end() && it->second->attempt == job.attempt) {
      it->second->cancel = true;
    }
  }
  for (const PointClaim& point : stop.points) {
    const auto sweep = sweeps_.find(point.sweep_id);
    if (sweep == sweeps_.end()) continue;
    if (const auto it = sweep->second->running.find(point.n);
        it != sweep->second->running.end() && it->second->attempt == point.attempt) {
      it->second->cancel = true;
    }
  }
}

void JobRunner::poll_work() {
  // The job queue first: an idle worker claims while the sweeps are looked up. Looked at here
  // rather than by a worker's claim, so that idle workers stay asleep (and allocate nothing)
  // while the queue is empty.
  if (store_.count_queued() > 0) {
    {
      std::lock_guard lock(mutex_);
      jobs_may_be_queued();
    }
    wake_.notify_all();
  }
  // Sweeps other nodes added; then every sweep is worth a look (another node may have planned
  // its next points, or its points come back from a node that died).
  for (const std::string& id : store_.active_sweeps()) submit_sweep(id);
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, sweep] : sweeps_) {
      if (!sweep->done) make_ready(id);
    }
  }
  wake_.notify_all();
}

void JobRunner::watch() {
  const auto renew_every = store_.lease() / 3;
  auto next_renew = std::chrono::steady_clock::now() + renew_every;
  auto next_poll = std::chrono::steady_clock::now() + kPollEvery;
  auto next_publish = std::chrono::steady_clock::now() + kPublishProgressEvery;
  bool failing = false;  // log a store failure once, not every tick
  for (;;) {
    HeldWork holding;
    std::vector<JobProgress> running;
    bool notified = false;
    bool publish = false;
    {
      std::unique_lock lock(mutex_);
      watch_wake_.wait_for(lock, kWatchTick, [this] { return watch_stopping_ || notified_; });
      if (watch_stopping_) break;
      notified = std::exchange(notified_, false);
      holding = held();
      publish = std::chrono::steady_clock::now() >= next_publish;
      if (publish) running = running_progress();
    }
    try {
      const auto now = std::chrono::steady_clock::now();
      if (publish) {
        next_publish = now + kPublishProgressEvery;
        store_.publish_progress(running);
      }
      if (!holding.empty()) {
        const HeldWork stop = store_.stop_requests(holding);
        if (!stop.empty()) {
          std::lock_guard lock(mutex_);
          stop_runs(stop);
        }
      }
      if (now >= next_renew) {
        next_renew = now + renew_every;
        const HeldWork lost = store_.renew_leases(holding);
        if (!lost.empty()) {
          log_line("lost the leases of " + std::to_string(lost.jobs.size()) + " jobs and " +
                   std::to_string(lost.points.size()) +
                   " sweep points (another node took them over): stopping them");
          std::lock_guard lock(mutex_);
          stop_runs(lost);
        }
        if (store_.reap_expired() > 0) notified = true;
      }
      if (notified || now >= next_poll) {
        next_poll = now + kPollEvery;
        poll_work();
      }
      if (failing) log_line("watcher: the store answers again");
      failing = false;
    } catch (const std::exception& e) {
      if (!failing) log_line(std::string("watcher: ") + e.what());
      failing = true;
    }
  }
}

void JobRunner::work() {
  lower_to_background_priority("simulation worker");
  // A claim or a result is retried through a database restart rather than dropped.
  wait_out_outages_on_this_thread();
  while (true) {
    std::vector<JobTask> jobs;
    std::vector<PointTask> points;
    std::shared_ptr<ActiveSweep> sweep;
    std::uint64_t epoch = 0;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || jobs_ready_ || !ready_sweeps_.empty(); });
      if (stopping_) break;
      if (!ready_sweeps_.empty() && (!jobs_ready_ || sweep_turn_)) {
        sweep_turn_ = false;
        const std::string id = ready_sweeps_.front();
        ready_sweeps_.pop_front();
        if (const auto it = sweeps_.find(id); it != sweeps_.end() && !it->second->done) {
          sweep = it->second;
        }
      } else {
        sweep_turn_ = !ready_sweeps_.empty();
        epoch = jobs_epoch_;
      }
    }
    // The store is called without mutex_: a database that does not answer holds up this
    // worker, not the requests that look at the runner.
    if (sweep) {
      try {
        points = next_points(sweep);
      } catch (const std::exception& e) {
        log_line("sweep " + sweep->id + ": points could not be claimed: " + e.what());
      }
      changes_.notify(sweep->id);  // a point claimed, or the sweep finished
      while (!points.empty()) {
        int go_on = 0;
        {
          std::lock_guard lock(mutex_);
          go_on = points_to_go_on_with(*sweep);
        }
        // With no one else waiting for a worker, the next points come with these results (one
        // commit instead of two).
        const std::vector<PointRecord> next = run_points(points, go_on);
        {
          std::lock_guard lock(mutex_);
          // The next points are held before these are let go: in_flight stays above zero, so
          // no other worker takes the sweep for finished and plans or ends it meanwhile.
          std::vector<PointTask> held = hold_points(sweep, next);
          for (const PointTask& point : points) {
            sweep->running.erase(point.point.n);
            --sweep->in_flight;
            --points_in_flight_;
          }
          points = std::move(held);
          if (points.empty()) {
            // The next points, the next generation or the end: next_points() sees which.
            if (!sweep->done) {
              make_ready(sweep->id);
            } else {
              forget_sweep(sweep->id);
            }
          }
        }
        changes_.notify(sweep->id);
      }
    } else {
      // Two jobs when the next two can share a loop (advance_together(), Store::claim_jobs()).
      std::vector<JobClaim> claimed;
      try {
        claimed = store_.claim_jobs(now_rfc3339(), 2);
      } catch (const std::exception& e) {
        log_line(std::string("jobs could not be claimed: ") + e.what());
      }
      {
        std::lock_guard lock(mutex_);
        // Nothing queued, and nothing submitted since this claim began: sleep until there is.
        if (claimed.empty() && epoch == jobs_epoch_) jobs_ready_ = false;
        for (const JobClaim& claim : claimed) {
          auto running = std::make_shared<Running>(claim.attempt);
          // Claimed as the server began to drain: back to the queue at once (run_jobs()).
          if (stopping_) running->requeue = true;
          running_[claim.id] = running;
          jobs.push_back({claim.id, std::move(running)});
        }
      }
      if (jobs.empty()) continue;
      for (const JobTask& job : jobs) changes_.notify(job.id);
      run_jobs(jobs);
      std::lock_guard lock(mutex_);
      for (const JobTask& job : jobs) {
        running_.erase(job.id);
        changes_.notify(job.id);
      }
    }
    idle_.notify_all();
  }
  --alive_;
}

std::vector<JobRunner::PointTask> JobRunner::next_points(
    const std::shared_ptr<ActiveSweep>& sweep) {
  std::lock_guard claiming(sweep->claiming);
  const std::string& id = sweep->id;
  const bool search = sweep->spec->mode == SweepMode::kSearch;
  const int limit = claim_limit(*sweep);
  const auto claim = [&] {
    std::vector<PointRecord> claimed =
        store_.claim_points(id, sweep->started ? std::nullopt : std::optional(now_rfc3339()),
                            limit);
    sweep->started = sweep->started || !claimed.empty();
    return claimed;
  };
  std::vector<PointRecord> claimed = claim();
  if (claimed.empty()) {
    {
      std::lock_guard lock(mutex_);
      // This process's last points of it are running: their end brings it back here.
      if (sweep->in_flight > 0 || sweep->done) return {};
    }
    const std::optional<SweepRecord> record = store_.find_sweep(id);
    if (!record || (record->status != kQueued && record->status != kRunning)) {
      std::lock_guard lock(mutex_);
      forget_sweep(id);
      return {};
    }
    // Points running on another node: the node that finishes the last one goes on.
    const std::map<std::string, std::int64_t> counts = store_.point_counts(id);
    if (counts.at(kRunning) > 0 || counts.at(kQueued) > 0) return {};
    const PlanOutcome planned = search || sweep->spec->mode == SweepMode::kOptimize
                                    ? plan(*sweep)
                                    : PlanOutcome::kDone;
    if (planned == PlanOutcome::kDone) {
      finish_sweep(*sweep);
      std::lock_guard lock(mutex_);
      forget_sweep(id);
      return {};
    }
    // Planned here, or by another node just now: claim them (or find them taken already).
    claimed = claim();
    if (claimed.empty()) return {};
  }
  std::lock_guard lock(mutex_);
  std::vector<PointTask> tasks = hold_points(sweep, claimed);
  // Points of a grid, random or study generation run in parallel; a search waits for each
  // result. A worker asleep wakes for the rest.
  if (!search && !sweep->done) make_ready(id);
  return tasks;
}

int JobRunner::claim_limit(const ActiveSweep& sweep) {
  // A waiting single job then waits for the pair: about 1.3 times one point.
  return sweep.spec->mode != SweepMode::kSearch && sweep.spec->simulations_per_point() == 1 ? 2
                                                                                             : 1;
}

std::vector<JobRunner::PointTask> JobRunner::hold_points(
    const std::shared_ptr<ActiveSweep>& sweep, const std::vector<PointRecord>& claimed) {
  std::vector<PointTask> tasks;
  for (const PointRecord& p : claimed) {
    PointTask task{sweep, p, std::make_shared<Running>(p.attempt)};
    // Canceled while the claim was on its way: stop at once. Claimed as the server began to
    // drain: back to the queue.
    if (sweep->done) task.running->cancel = true;
    if (stopping_) task.running->requeue = true;
    sweep->running[p.n] = task.running;
    ++sweep->in_flight;
    ++points_in_flight_;
    tasks.push_back(std::move(task));
  }
  return tasks;
}

int JobRunner::points_to_go_on_with(const ActiveSweep& sweep) const {
  if (stopping_ || sweep.done || jobs_ready_ || sweep.spec->mode == SweepMode::kSearch) return 0;
  // This sweep is in the ready list while its points run (other workers join it); another
  // sweep there waits for its turn.
  const bool other_waits = std::any_of(ready_sweeps_.begin(), ready_sweeps_.end(),
                                       [&](const std::string& id) { return id != sweep.id; });
  return other_waits ? 0 : claim_limit(sweep);
}

JobRunner::PlanOutcome JobRunner::plan(ActiveSweep& sweep) {
  const SweepSpec& spec = *sweep.spec;
  // kBusy unless the planner says otherwise: the sweep is no longer active, or another node
  // planned its next points first.
  PlanOutcome outcome = PlanOutcome::kBusy;
  try {
    // A search plans from all its evaluations; a study from those since its planner's last
    // batch (the earlier ones it has consumed).
    const auto from = spec.mode == SweepMode::kSearch
                          ? std::int64_t{0}
                          : static_cast<std::int64_t>(sweep.planner->consumed());
    store_.plan_points(sweep.id, from, [&](const std::vector<PointRecord>& stored) {
             outcome = PlanOutcome::kBusy;
             // Planned by another node meanwhile (not finished yet), or canceled: nothing.
             std::vector<std::string> values;
             if (!all_finished(stored)) return values;
             if (spec.mode == SweepMode::kSearch) {
               const std::optional<std::vector<SearchEvaluation>> done =
                   search_evaluations(stored, spec.metric);
               if (!done) return values;
               const SearchStep step = plan_search(spec, *done);
               if (step.kind == SearchStep::Kind::kEvaluate) {
                 values.push_back(json::array({step.value}).dump());
                 outcome = PlanOutcome::kPlanned;
               } else {
                 outcome = PlanOutcome::kDone;
               }
               return values;
             }
             // A study: the planner catches up on every evaluation since its last batch (some
             // may be of batches another node planned) and gives the batch after them.
             const std::optional<std::vector<DesignEvaluation>> fresh =
                 study_evaluations(stored, 0);
             if (!fresh) return values;
             const StudyStep step = sweep.planner->next(*fresh);
             if (step.kind == StudyStep::Kind::kDone) {
               outcome = PlanOutcome::kDone;
               return values;
             }
             if (sweep.planner->consumed() != static_cast<std::size_t>(from) + stored.size()) {
               throw std::logic_error("the study planner's batch does not follow the stored points");
             }
             for (const std::vector<double>& design : step.designs) {
               values.push_back(json(design).dump());
             }
             outcome = PlanOutcome::kPlanned;
             return values;
           });
    return outcome;
  } catch (const StoreError&) {
    throw;
  } catch (const std::exception& e) {
    log_line("sweep " + sweep.id + ": the planner failed: " + e.what());
    store_.finish_sweep(sweep.id, kFailed, now_rfc3339(), std::nullopt,
                        problem_text(500, "Study planner failed", e.what()));
    {
      std::lock_guard lock(mutex_);
      forget_sweep(sweep.id);
    }
    throw;
  }
}

void JobRunner::finish_sweep(ActiveSweep& sweep) {
  if (sweep.spec->mode == SweepMode::kSearch) {
    finish_search(sweep);
  } else if (sweep.spec->mode == SweepMode::kOptimize) {
    finish_study(sweep);
  } else {
    store_.finish_sweep(sweep.id, kSucceeded, now_rfc3339(), std::nullopt, std::nullopt);
  }
}

void JobRunner::finish_search(ActiveSweep& sweep) {
  const SweepSpec& spec = *sweep.spec;
  const std::optional<std::vector<SearchEvaluation>> done =
      search_evaluations(store_.points(sweep.id), spec.metric);
  if (!done) return;  // the sweep was canceled and is final already
  const SearchStep step = plan_search(spec, *done);
  if (step.kind == SearchStep::Kind::kFound) {
    json result = {{"param", spec.parameters[0].pointer},
                   {"value", step.value},
                   {"metric", spec.metric},
                   {"metric_value", step.metric_value},
                   {"target", spec.target},
                   {"evaluations", done->size()}};
    store_.finish_sweep(sweep.id, kSucceeded, now_rfc3339(), result.dump(), std::nullopt);
  } else {
    store_.finish_sweep(
        sweep.id, kFailed, now_rfc3339(), std::nullopt,
        problem_text(422, "Search range does not bracket the target", step.message));
  }
}

void JobRunner::finish_study(ActiveSweep& sweep) {
  const std::optional<std::vector<DesignEvaluation>> done =
      study_evaluations(store_.points(sweep.id), 0);
  if (!done) return;  // the study was canceled and is final already
  json result = summarize_study(*sweep.spec, *done);
  result["stopped"] =
      done->size() >= static_cast<std::size_t>(sweep.spec->total_points()) ? "budget" : "converged";
  store_.finish_sweep(sweep.id, kSucceeded, now_rfc3339(), result.dump(), std::nullopt);
}

namespace {

// A point's error from the exception its evaluation threw.
std::string point_error(const std::exception_ptr& thrown, const std::string& what) {
  try {
    std::rethrow_exception(thrown);
  } catch (const InputError& e) {
    return problem_json(422, "", e.what(), {{e.path(), e.what()}}).dump();
  } catch (const ApiError& e) {
    return problem_json(e.status(), e.title(), e.what(), e.errors()).dump();
  } catch (const std::exception& e) {
    log_line(what + ": internal error: " + e.what());
  }
  return problem_text(500, "", "the simulation failed with an internal error");
}

}  // namespace

std::vector<PointRecord> JobRunner::run_points(const std::vector<PointTask>& tasks, int go_on) {
  // One entry per task: its simulations (a grid, random or search point is one job; a study's
  // design is one per robust sample, its metrics aggregated over them) and their results.
  struct Evaluation {
    std::vector<JobSpec> jobs;
    std::vector<std::shared_ptr<const DesiredPath>> desired;
    std::vector<std::optional<Result>> results;
    std::optional<std::string> error;  // set when the point failed before or in a simulation
  };
  std::vector<Evaluation> evaluations(tasks.size());
  struct Run {
    std::size_t task;
    std::size_t k;
  };
  std::vector<Run> runs;
  // Task i's error from the exception being handled.
  const auto failure = [&tasks](std::size_t i) {
    return point_error(std::current_exception(), "sweep " + tasks[i].sweep->id + " point " +
                                                     std::to_string(tasks[i].point.n));
  };
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    const PointTask& task = tasks[i];
    const SweepSpec& spec = *task.sweep->spec;
    Evaluation& e = evaluations[i];
    try {
      const json values = json::parse(task.point.values);
      e.jobs = spec.mode == SweepMode::kOptimize
                   ? design_jobs(spec, values, task.sweep->draws)
                   : std::vector<JobSpec>{point_job(spec, values)};
      e.results.resize(e.jobs.size());
      for (std::size_t k = 0; k < e.jobs.size(); ++k) {
        // The desired path depends on the nominal robot, the trajectory and the time grid
        // only: every point and robust sample of a sweep that varies gains shares one.
        e.desired.push_back(desired_.get(e.jobs[k].scenario));
        runs.push_back({i, k});
      }
    } catch (...) {
      e.error = failure(i);
    }
  }
  const auto hook = [&](const Run& run) -> ProgressHook {
    Running& running = *tasks[run.task].running;
    const double share = 1.0 / static_cast<double>(evaluations[run.task].jobs.size());
    return [&running, k = run.k, share](double done) {
      running.progress = (static_cast<double>(k) + done) * share;
      return !running.cancel && !running.requeue;
    };
  };
  // Two at a time, in the two lanes of simulate_pair(): bit for bit each run alone, in about
  // 0.65 of the time of two (BM_PaperScenarioPairSharedDesired).
  for (std::size_t r = 0; r < runs.size(); r += 2) {
    const Run& a = runs[r];
    Evaluation& ea = evaluations[a.task];
    try {
      if (r + 1 < runs.size()) {
        const Run& b = runs[r + 1];
        Evaluation& eb = evaluations[b.task];
        std::array<Result, 2> pair = simulate_pair(
            ea.jobs[a.k].scenario, eb.jobs[b.k].scenario, hook(a), hook(b),
            ea.desired[a.k].get(), eb.desired[b.k].get());
        ea.results[a.k] = std::move(pair[0]);
        eb.results[b.k] = std::move(pair[1]);
      } else {
        ea.results[a.k] = simulate(ea.jobs[a.k].scenario, hook(a), ea.desired[a.k].get());
      }
    } catch (...) {
      // Each scenario was validated when its job was built: this is an internal error, and
      // it fails both points of the pair.
      for (std::size_t j = r; j < std::min(r + 2, runs.size()); ++j) {
        evaluations[runs[j].task].error = failure(runs[j].task);
      }
    }
  }
  std::vector<PointResult> finished;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    try {
      if (std::optional<PointResult> r = point_result(
              tasks[i], evaluations[i].jobs, evaluations[i].results, evaluations[i].error)) {
        finished.push_back(std::move(*r));
      }
    } catch (...) {
      finished.push_back({tasks[i].point.n, tasks[i].point.attempt, kFailed, std::nullopt,
                          failure(i), std::nullopt});
    }
  }
  // All put back into the queue (a drain): nothing to store, nothing more to claim.
  if (finished.empty()) return {};
  const std::string& sweep_id = tasks.front().sweep->id;  // the points of one sweep
  std::vector<PointRecord> next;
  try {
    std::size_t stored = 0;
    if (go_on > 0) {
      Store::FinishedAndClaimed done = store_.finish_and_claim_points(sweep_id, finished, go_on);
      stored = done.stored;
      next = std::move(done.claimed);
    } else {
      stored = store_.finish_points(sweep_id, finished);
    }
    if (stored < finished.size()) {
      // Taken over by another node after this one's lease ran out: its result stands.
      log_line("sweep " + sweep_id + ": " + std::to_string(finished.size() - stored) +
               " point results refused, their claims are no longer current");
      for (std::size_t i = stored; i < finished.size(); ++i) metrics_.observe_refused("point");
    }
  } catch (const std::exception& e) {
    log_line("sweep " + sweep_id + ": could not store the results of " +
             std::to_string(finished.size()) + " points: " + e.what());
  }
  for (const PointResult& r : finished) metrics_.observe_point(r.status);
  return next;
}

std::optional<PointResult> JobRunner::point_result(
    const PointTask& task, const std::vector<JobSpec>& jobs,
    const std::vector<std::optional<Result>>& results, std::optional<std::string> error) {
  Running& running = *task.running;
  const SweepSpec& sweep_spec = *task.sweep->spec;
  const bool simulated = !error;
  std::string status = simulated ? kSucceeded : kFailed;
  std::optional<std::string> metrics;
  std::optional<std::string> samples;
  std::vector<json> sample_metrics;
  json sample_list = json::array();
  // In sample order up to the first that did not succeed, as if they had run one by one.
  for (std::size_t k = 0; k < jobs.size() && status == kSucceeded; ++k) {
    const Result& result = *results[k];
    json sample = {{"k", k}};
    if (sweep_spec.robust) {
      for (std::size_t p = 0; p < sweep_spec.robust->parameters.size(); ++p) {
        sample["draws"][sweep_spec.robust->parameters[p].pointer] = task.sweep->draws[k][p];
      }
    }
    switch (result.outcome) {
      case Outcome::kSucceeded:
        sample_metrics.push_back(to_json(result.metrics));
        sample["status"] = kSucceeded;
        sample["metrics"] = sample_metrics.back();
        break;
      case Outcome::kDiverged:
        status = kFailed;
        error = problem_text(422, "Simulation diverged",
                             jobs.size() > 1
                                 ? "robust sample " + std::to_string(k) + ": " + result.message
                                 : result.message);
        sample["status"] = kFailed;
        sample["error"] = result.message;
        break;
      case Outcome::kCanceled:
        if (running.requeue && !running.cancel) {
          store_.requeue_point(task.sweep->id, task.point.n, task.point.attempt);
          return std::nullopt;
        }
        status = kCanceled;
        break;
    }
    sample_list.push_back(std::move(sample));
  }
  if (status == kSucceeded) metrics = aggregate_metrics(sweep_spec, sample_metrics).dump();
  if (sweep_spec.robust && simulated) samples = sample_list.dump();
  return PointResult{task.point.n, task.point.attempt, status, metrics, error, samples};
}

void JobRunner::run_jobs(const std::vector<JobTask>& tasks) {
  // Each job: its stored spec and shared desired path, or the error that ended it before it
  // ran; then its result, simulated two at a time in simulate_pair()'s lanes.
  struct Prepared {
    std::chrono::steady_clock::time_point started;
    std::optional<JobSpec> spec;
    std::shared_ptr<const DesiredPath> desired;
    std::optional<Result> result;
    std::optional<JobOutcome> failed;
    bool gone = false;  // deleted while queued
  };
  const auto fail = [](const std::string& id, const std::exception_ptr& thrown) {
    JobOutcome outcome;
    outcome.status = kFailed;
    try {
      std::rethrow_exception(thrown);
    } catch (const InputError& e) {
      outcome.error = problem_json(422, "", e.what(), {{e.path(), e.what()}}).dump();
    } catch (const std::exception& e) {
      log_line("job " + id + ": internal error: " + e.what());
      outcome.error = problem_text(500, "", "the simulation failed with an internal error");
    }
    return outcome;
  };
  std::vector<Prepared> jobs(tasks.size());
  std::vector<std::size_t> runnable;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    Prepared& job = jobs[i];
    job.started = std::chrono::steady_clock::now();
    try {
      const std::optional<JobRecord> record = store_.find(tasks[i].id);
      if (!record) {
        job.gone = true;
        continue;
      }
      job.spec = parse_job_spec(nlohmann::json::parse(record->spec));
      // Shared with every job and sweep point on the same path; the trace codec's replay reads
      // it too, so storing the trace recomputes no desired state.
      job.desired = desired_.get(job.spec->scenario);
      runnable.push_back(i);
    } catch (...) {
      job.failed = fail(tasks[i].id, std::current_exception());
    }
  }
  // Watchers hear of each percent: often enough for a progress bar, rarely enough to cost
  // nothing measurable (a look-up when nobody watches).
  std::vector<int> percent(tasks.size(), 0);
  const auto hook = [&](std::size_t i) -> ProgressHook {
    return [this, &id = tasks[i].id, &running = *tasks[i].running, &percent = percent[i]](
               double done) {
      running.progress = done;
      if (const int now = static_cast<int>(done * 100.0); now != percent) {
        percent = now;
        changes_.notify(id);
      }
      return !running.cancel && !running.requeue;
    };
  };
  // Stores job i's outcome as soon as it is known.
  const auto finish = [&](std::size_t i) {
    Prepared& job = jobs[i];
    const std::string& id = tasks[i].id;
    JobOutcome outcome;
    EncodedTrace encoded;
    if (job.failed) {
      outcome = *job.failed;
    } else {
      try {
        if (!complete_job(id, *tasks[i].running, *job.spec, job.desired.get(), *job.result,
                          outcome, encoded)) {
          return;  // re-queued
        }
      } catch (...) {
        outcome = fail(id, std::current_exception());
      }
    }
    outcome.finished_at = now_rfc3339();
    outcome.attempt = tasks[i].running->attempt;
    store_outcome(id, outcome);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - job.started).count();
    metrics_.observe_job(outcome.status, seconds);
  };
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    if (jobs[i].failed) finish(i);
  }
  if (runnable.size() == 2) {
    // Together while both run, in simulate_pair()'s two lanes; the first to end is stored
    // before the other goes on alone. (Two are claimed only when their shapes pair.)
    const std::size_t a = runnable[0];
    const std::size_t b = runnable[1];
    std::optional<Simulation> run_a;
    std::optional<Simulation> run_b;
    Trace trace_a(0, jobs[a].spec->scenario.channel_count());
    Trace trace_b(0, jobs[b].spec->scenario.channel_count());
    try {
      run_a.emplace(jobs[a].spec->scenario, jobs[a].desired.get());
      run_b.emplace(jobs[b].spec->scenario, jobs[b].desired.get());
      if (can_advance_together(*run_a, *run_b)) {
        trace_a.reserve(static_cast<std::size_t>(jobs[a].spec->scenario.sample_count()));
        trace_b.reserve(static_cast<std::size_t>(jobs[b].spec->scenario.sample_count()));
        advance_together(*run_a, trace_a, hook(a), *run_b, trace_b, hook(b));
        const auto all = std::numeric_limits<std::int64_t>::max();
        for (const std::size_t i : run_a->ended() ? std::array{a, b} : std::array{b, a}) {
          Simulation& run = i == a ? *run_a : *run_b;
          Trace& trace = i == a ? trace_a : trace_b;
          run.advance(trace, all, hook(i));
          jobs[i].result = result_of(run, std::move(trace));
          finish(i);
        }
        return;
      }
    } catch (...) {
      // Each scenario was validated when its spec was parsed: an internal error.
      for (const std::size_t i : {a, b}) {
        if (jobs[i].result) continue;  // stored already
        jobs[i].failed = fail(tasks[i].id, std::current_exception());
        finish(i);
      }
      return;
    }
    runnable = {a, b};  // one after the other below
  }
  for (const std::size_t a : runnable) {
    try {
      jobs[a].result = simulate(jobs[a].spec->scenario, hook(a), jobs[a].desired.get());
    } catch (...) {
      jobs[a].failed = fail(tasks[a].id, std::current_exception());
    }
    finish(a);
  }
}

bool JobRunner::complete_job(const std::string& id, const Running& running, const JobSpec& spec,
                             const DesiredPath* desired, const Result& result,
                             JobOutcome& outcome, EncodedTrace& encoded) {
  const auto keep_trace = [&](bool complete) {
    encoded = encode_trace(result.trace, &spec.scenario, desired);
    outcome.trace = &encoded;
    outcome.trace_complete = complete;
  };
  const auto keep_metrics = [&] {
    outcome.metrics = to_json(result.metrics).dump();
    try {
      nlohmann::json bounds = to_json(bounds_.get(spec.scenario.robot, spec.scenario.trajectory));
      if (const std::optional<std::string> assumes = bounds_assumption(spec.scenario.actuator)) {
        bounds["assumes"] = *assumes;
      }
      outcome.bounds = bounds.dump();
    } catch (const InputError&) {
      // An arm whose bounds overflow a double still ran: its result is stored without them.
      outcome.bounds.reset();
    }
  };
  switch (result.outcome) {
    case Outcome::kSucceeded:
      outcome.status = kSucceeded;
      keep_metrics();
      keep_trace(true);
      break;
    case Outcome::kDiverged:
      outcome.status = kFailed;
      outcome.error = problem_text(422, "Simulation diverged", result.message);
      // The samples up to the divergence, every one finite, and their metrics and bounds:
      // what a user debugs it with (served marked incomplete).
      keep_metrics();
      keep_trace(false);
      break;
    case Outcome::kCanceled:
      if (running.requeue && !running.cancel) {
        store_.requeue(id, running.attempt);
        log_line("job " + id + ": re-queued for the next start");
        return false;
      }
      outcome.status = kCanceled;
      keep_metrics();  // of the samples up to the stop
      keep_trace(false);
      break;
  }
  return true;
}

void JobRunner::store_outcome(const std::string& id, JobOutcome& outcome) {
  try {
    if (!store_.finish(id, outcome)) {
      // Its lease ran out and another node took the job over (or it was deleted): the
      // result stored under the current claim stands.
      log_line("job " + id + ": result refused, claim " + std::to_string(outcome.attempt) +
               " is no longer current");
      metrics_.observe_refused("job");
    }
  } catch (const std::exception& e) {
    // Typically a full disk: keep the job's record truthful without its trace.
    log_line("job " + id + ": could not store the result: " + e.what());
    JobOutcome failed;
    failed.attempt = outcome.attempt;
    failed.status = kFailed;
    failed.finished_at = outcome.finished_at;
    failed.error = problem_text(
        507, "Result not stored",
        "the simulation ran but its result could not be written to the database (disk full or "
        "I/O error); submit the job again once space is available");
    try {
      store_.finish(id, failed);
    } catch (const std::exception& again) {
      log_line("job " + id + ": could not mark it failed either: " + again.what());
    }
    outcome.status = kFailed;
  }
}

}  // namespace smcsim::server
