#include "jobs/job_runner.hpp"

#include <exception>

#include <nlohmann/json.hpp>

#include "api/problem.hpp"
#include "jobs/bounds_cache.hpp"
#include "jobs/job_spec.hpp"
#include "log.hpp"
#include "metrics.hpp"
#include "smcsim/bounds.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim::server {
namespace {

std::string problem_text(int status, const std::string& title, const std::string& detail) {
  return problem_json(status, title, detail).dump();
}

}  // namespace

JobRunner::JobRunner(JobStore& store, Metrics& metrics, BoundsCache& bounds, int workers)
    : store_(store), metrics_(metrics), bounds_(bounds) {
  const std::vector<std::string> pending = store_.recover();
  queue_.assign(pending.begin(), pending.end());
  if (!pending.empty()) log_line("recovered " + std::to_string(pending.size()) + " queued jobs");
  // Counted before they start, so /readyz right after start-up does not race the threads.
  alive_ = workers;
  for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { work(); });
}

JobRunner::~JobRunner() {
  stop(std::chrono::milliseconds(0));
}

void JobRunner::submit(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back(id);
  }
  wake_.notify_one();
}

JobRunner::CancelResult JobRunner::cancel(const std::string& id) {
  std::lock_guard lock(mutex_);
  if (const auto it = running_.find(id); it != running_.end()) {
    it->second->cancel = true;
    return CancelResult::kStopping;
  }
  // Under the same lock as the workers' claim: a job is either claimed or canceled, never both.
  if (store_.cancel_queued(id, now_rfc3339())) {
    std::erase(queue_, id);
    return CancelResult::kCanceledQueued;
  }
  return CancelResult::kNotActive;
}

std::optional<double> JobRunner::progress(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = running_.find(id);
  if (it == running_.end()) return std::nullopt;
  return it->second->progress.load();
}

std::size_t JobRunner::queue_depth() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

bool JobRunner::workers_alive() const {
  std::lock_guard lock(mutex_);
  return !stopping_ && alive_.load() == static_cast<int>(threads_.size());
}

void JobRunner::stop(std::chrono::milliseconds grace) {
  std::unique_lock lock(mutex_);
  if (threads_.empty()) return;
  stopping_ = true;
  wake_.notify_all();
  if (!idle_.wait_for(lock, grace, [this] { return running_.empty(); })) {
    log_line("drain: " + std::to_string(running_.size()) +
             " running jobs did not finish in time, re-queuing them");
    for (auto& [id, running] : running_) running->requeue = true;
  }
  std::vector<std::thread> threads = std::move(threads_);
  threads_.clear();
  lock.unlock();
  for (std::thread& t : threads) t.join();
}

void JobRunner::work() {
  while (true) {
    std::string id;
    std::shared_ptr<Running> running;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (stopping_) break;
      id = queue_.front();
      queue_.pop_front();
      try {
        if (!store_.claim(id, now_rfc3339())) continue;  // canceled or deleted meanwhile
      } catch (const std::exception& e) {
        log_line("job " + id + ": could not be claimed: " + e.what());
        continue;
      }
      running = std::make_shared<Running>();
      running_[id] = running;
    }
    run(id, *running);
    {
      std::lock_guard lock(mutex_);
      running_.erase(id);
    }
    idle_.notify_all();
  }
  --alive_;
}

void JobRunner::run(const std::string& id, Running& running) {
  const auto started = std::chrono::steady_clock::now();
  JobOutcome outcome;
  Result result;
  std::string status;
  try {
    const std::optional<JobRecord> record = store_.find(id);
    if (!record) return;  // deleted while queued
    const JobSpec spec = parse_job_spec(nlohmann::json::parse(record->spec));
    result = simulate(spec.scenario, [&running](double done) {
      running.progress = done;
      return !running.cancel && !running.requeue;
    });
    switch (result.outcome) {
      case Outcome::kSucceeded:
        outcome.status = kSucceeded;
        outcome.metrics = to_json(result.metrics).dump();
        outcome.bounds = to_json(bounds_.get(spec.scenario.robot, spec.scenario.trajectory)).dump();
        outcome.trace = &result.trace;
        break;
      case Outcome::kDiverged:
        outcome.status = kFailed;
        outcome.error = problem_text(422, "Simulation diverged", result.message);
        break;
      case Outcome::kCanceled:
        if (running.requeue && !running.cancel) {
          store_.requeue(id);
          log_line("job " + id + ": re-queued for the next start");
          return;
        }
        outcome.status = kCanceled;
        break;
    }
  } catch (const InputError& e) {
    outcome.status = kFailed;
    outcome.error = problem_json(422, "", e.what(), {{e.path(), e.what()}}).dump();
  } catch (const std::exception& e) {
    log_line("job " + id + ": internal error: " + e.what());
    outcome.status = kFailed;
    outcome.error = problem_text(500, "", "the simulation failed with an internal error");
  }
  outcome.finished_at = now_rfc3339();
  try {
    store_.finish(id, outcome);
  } catch (const std::exception& e) {
    // Typically a full disk: keep the job's record truthful without its trace.
    log_line("job " + id + ": could not store the result: " + e.what());
    JobOutcome failed;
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
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  metrics_.observe_job(outcome.status, seconds);
}

}  // namespace smcsim::server
