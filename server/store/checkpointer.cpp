#include "store/checkpointer.hpp"

#include <sqlite3.h>

#include <exception>

#include "log.hpp"
#include "thread_priority.hpp"

namespace smcsim::server {

WalCheckpointer::WalCheckpointer(const std::string& path, Database& writer)
    : db_(path), writer_(writer) {
  // The WAL file is cut back to this size when it restarts, instead of keeping its largest.
  writer_.exec("PRAGMA journal_size_limit = " + std::to_string(std::int64_t{kRestartPages} * 4096));
  // sqlite3_wal_hook replaces the automatic checkpoint (which is itself a WAL hook).
  sqlite3_wal_hook(writer_.handle(), &WalCheckpointer::on_commit, this);
  thread_ = std::thread([this] { run(); });
}

WalCheckpointer::~WalCheckpointer() {
  sqlite3_wal_hook(writer_.handle(), nullptr, nullptr);
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

std::int64_t WalCheckpointer::checkpoints() const {
  std::lock_guard lock(mutex_);
  return checkpoints_;
}

int WalCheckpointer::on_commit(void* self, sqlite3* db, const char* name, int wal_pages) {
  // On the writer's thread, after its commit. Normally only a flag and a notify.
  auto* checkpointer = static_cast<WalCheckpointer*>(self);
  if (wal_pages >= kRestartPages) {
    // The thread's PASSIVE checkpoints copy the WAL while writes go on, but they never let it
    // start over: under constant writes it grew to 500 MB (measured at 264 jobs/s). Here no
    // other writer can get in (the store has one writer connection and one lock), so a
    // RESTART succeeds at once and copies only what the thread has not copied yet; the next
    // write starts the WAL from its beginning. SQLite runs one checkpoint at a time, so first
    // wait for the thread's to end (it needs nothing this writer holds).
    {
      std::unique_lock lock(checkpointer->mutex_);
      checkpointer->idle_.wait(lock, [checkpointer] { return !checkpointer->checkpointing_; });
      checkpointer->checkpointing_ = true;
    }
    const int rc = sqlite3_wal_checkpoint_v2(db, name, SQLITE_CHECKPOINT_RESTART, nullptr, nullptr);
    {
      std::lock_guard lock(checkpointer->mutex_);
      checkpointer->checkpointing_ = false;
      ++checkpointer->checkpoints_;
    }
    checkpointer->idle_.notify_all();
    // BUSY if a reader held its snapshot for the whole busy timeout, LOCKED if this
    // connection still has a statement open (a commit made while a SELECT was not yet reset):
    // both leave the WAL as it is and the next commit tries again. Nothing is lost.
    if (rc != SQLITE_OK && rc != SQLITE_BUSY && rc != SQLITE_LOCKED) {
      log_line(std::string("wal checkpoint (restart) failed: ") + sqlite3_errmsg(db));
    }
    return SQLITE_OK;
  }
  if (wal_pages >= kWakePages) {
    {
      std::lock_guard lock(checkpointer->mutex_);
      checkpointer->due_ = true;
    }
    checkpointer->wake_.notify_one();
  }
  return SQLITE_OK;
}

void WalCheckpointer::run() {
  // Background work, like the simulation workers: GET job p99 with the workers saturated was
  // 9.8-11.0 ms with this thread at nice 0 and 8.4-9.2 ms at nice 10 (3 runs each). It
  // still gets every idle cycle, and the WAL hook's RESTART bounds the WAL if it falls behind.
  lower_to_background_priority("WAL checkpointer");
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return due_ || stop_; });
    if (stop_) return;
    due_ = false;
    idle_.wait(lock, [this] { return !checkpointing_; });  // the hook's RESTART, if any
    checkpointing_ = true;
    lock.unlock();
    // A failed checkpoint loses nothing (the WAL keeps every commit) and the next wake
    // retries, so it is logged, never thrown out of this thread.
    try {
      int wal_pages = 0;
      int copied = 0;
      const int rc = sqlite3_wal_checkpoint_v2(db_.handle(), nullptr, SQLITE_CHECKPOINT_PASSIVE,
                                               &wal_pages, &copied);
      if (rc != SQLITE_OK && rc != SQLITE_BUSY) {
        log_line(std::string("wal checkpoint failed: ") + sqlite3_errmsg(db_.handle()));
      }
    } catch (const std::exception& e) {
      log_line(std::string("wal checkpoint failed: ") + e.what());
    }
    lock.lock();
    checkpointing_ = false;
    ++checkpoints_;
    idle_.notify_all();
  }
}

}  // namespace smcsim::server
