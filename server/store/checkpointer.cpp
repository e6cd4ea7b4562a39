#include "store/checkpointer.hpp"

#include <sqlite3.h>

#include <exception>

#include "log.hpp"

namespace smcsim::server {

WalCheckpointer::WalCheckpointer(const std::string& path, Database& writer)
    : db_(path), writer_(writer) {
  // The WAL file is cut back to this size when it restarts, instead of keeping its largest.
  writer_.exec("PRAGMA journal_size_limit = " +
               std::to_string(std::int64_t{kRestartPages} * 4096));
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

int WalCheckpointer::on_commit(void* self, sqlite3* /*db*/, const char* /*name*/,
                               int wal_pages) {
  // On the writer's thread, inside its commit: only a flag and a notify.
  auto* checkpointer = static_cast<WalCheckpointer*>(self);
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
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return due_ || stop_; });
    if (stop_) return;
    due_ = false;
    lock.unlock();
    // A failed checkpoint loses nothing (the WAL keeps every commit) and the next wake
    // retries, so it is logged, never thrown out of this thread.
    try {
      int wal_pages = 0;
      int copied = 0;
      int rc = sqlite3_wal_checkpoint_v2(db_.handle(), nullptr, SQLITE_CHECKPOINT_PASSIVE,
                                         &wal_pages, &copied);
      if (rc == SQLITE_OK && wal_pages >= kRestartPages) {
        rc = sqlite3_wal_checkpoint_v2(db_.handle(), nullptr, SQLITE_CHECKPOINT_RESTART,
                                       &wal_pages, &copied);
      }
      if (rc != SQLITE_OK && rc != SQLITE_BUSY) {
        log_line(std::string("wal checkpoint failed: ") + sqlite3_errmsg(db_.handle()));
      }
    } catch (const std::exception& e) {
      log_line(std::string("wal checkpoint failed: ") + e.what());
    }
    lock.lock();
    ++checkpoints_;
  }
}

}  // namespace smcsim::server
