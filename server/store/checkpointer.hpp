#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "store/sqlite.hpp"

namespace smcsim::server {

/// Checkpoints the WAL of one database on its own connection and thread, so that no writer
/// waits for a checkpoint. SQLite's automatic checkpoint runs inside the commit that crosses
/// 1,000 WAL pages, on the committing thread and under our single writer's lock: with a
/// 680 kB trace per job that was every few jobs, and it copied the WAL into the database and
/// fsynced it while both workers waited (measured: CPUs 42-51 % idle at 138-189 jobs/s).
///
/// The writer's automatic checkpoint is replaced by a WAL hook that only wakes this thread
/// once the WAL holds kWakePages pages. The thread runs a PASSIVE checkpoint, which copies
/// what it can without blocking anyone. Under constant writes that never lets the WAL start
/// over (it grew to 500 MB), so once it holds kRestartPages the hook itself runs a RESTART
/// checkpoint on the writer's connection: it copies only what the thread has not, and the next
/// write starts the WAL from the beginning; PRAGMA journal_size_limit cuts the file back. The
/// WAL stays within kRestartPages pages plus one transaction; the commit that reaches it waits
/// for a checkpoint the thread is running to end first.
class WalCheckpointer {
 public:
  static constexpr int kWakePages = 1000;     ///< SQLite's own autocheckpoint threshold
  static constexpr int kRestartPages = 16384;  ///< 64 MiB with 4 KiB pages

  /// Hooks `writer` (switching off its automatic checkpoint) and starts the thread. `path`
  /// is the database both connections open. `writer` must be the database's only writer.
  WalCheckpointer(const std::string& path, Database& writer);
  /// Stops the thread; the last connection to close checkpoints what is left.
  ~WalCheckpointer();
  WalCheckpointer(const WalCheckpointer&) = delete;
  WalCheckpointer& operator=(const WalCheckpointer&) = delete;

  /// Checkpoints run so far (PASSIVE and RESTART).
  [[nodiscard]] std::int64_t checkpoints() const;

 private:
  static int on_commit(void* self, sqlite3* db, const char* name, int wal_pages);
  void run();

  Database db_;
  Database& writer_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;  // due_ or stop_ set
  std::condition_variable idle_;  // checkpointing_ cleared
  bool due_ = false;
  bool checkpointing_ = false;  // by the thread or by the hook's RESTART
  bool stop_ = false;
  std::int64_t checkpoints_ = 0;
  std::thread thread_;
};

}  // namespace smcsim::server
