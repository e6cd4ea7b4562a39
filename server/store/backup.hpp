#pragma once
// A consistent copy of a live database with SQLite's online backup API, written atomically.

#include <chrono>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

namespace smcsim::server {

/// A backup that did not happen; the message names the file and what to do. Nothing was
/// written at the destination (a temporary file, if one was made, is removed).
class BackupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// How backup_database copies.
struct BackupOptions {
  bool force = false;  ///< replace an existing destination (refused otherwise)
  /// Pages copied per sqlite3_backup_step; each step reads one snapshot of the source and
  /// releases it before the next. -1: the whole database in one step.
  int pages_per_step = 1024;
  /// A write to the source by another connection between two steps restarts the copy from
  /// page 1. After this many restarts the rest is copied in one step (one snapshot: in WAL mode
  /// the server's writers go on meanwhile), so a busy server cannot keep the backup from ending.
  int max_restarts = 2;
  /// How long to keep retrying while a step answers SQLITE_BUSY or SQLITE_LOCKED.
  std::chrono::milliseconds busy_timeout{10'000};
  /// Called after every successful step with the pages left and the source's page count (tests
  /// use it to write between steps).
  std::function<void(int remaining, int page_count)> on_step;
};

/// What backup_database did.
struct BackupReport {
  std::int64_t pages = 0;  ///< pages in the copy
  std::int64_t bytes = 0;  ///< size of the copy's file
  double seconds = 0;      ///< from opening the source to the rename
  int steps = 0;           ///< sqlite3_backup_step calls that copied pages
  int restarts = 0;        ///< times the copy started over because the source changed
};

/// Copies the SQLite database at `from` to `to` while other processes may be writing to it.
/// The copy goes into `to`.tmp-XXXXXX in the same directory, passes PRAGMA integrity_check,
/// is fsynced and renamed over `to` (then the directory is fsynced), so `to` is either absent,
/// its old content, or a complete checked copy. The source is opened read-only and never
/// created or changed. Throws BackupError when `from` is missing or not a database, `to`
/// exists (without options.force), is a directory, looks open by SQLite (a `to`-wal or
/// `to`-shm beside it) or is the source itself, or when any step fails.
BackupReport backup_database(const std::string& from, const std::string& to,
                             const BackupOptions& options = {});

}  // namespace smcsim::server
