#include "store/backup.hpp"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <system_error>
#include <thread>
#include <vector>

#include "store/sqlite.hpp"

namespace smcsim::server {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string errno_text(int error) {
  return std::error_code(error, std::generic_category()).message();
}

// The source, with a raw handle: Database creates a missing file and switches it to WAL, and a
// backup must neither create nor change its source. Not SQLITE_OPEN_READONLY: a read-only
// connection to a WAL database that no server has open creates its -wal and -shm and leaves
// them behind, owned by whoever ran the backup (root from cron, say), and a server running as
// another user then cannot open the database. Opened read-write, the last connection to close
// removes them; query_only refuses any write. (SQLite opens a write-protected file read-only.)
class Source {
 public:
  explicit Source(const std::string& path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX,
                        nullptr) != SQLITE_OK) {
      const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close_v2(db_);
      db_ = nullptr;
      throw BackupError("cannot open source database " + path + ": " + why);
    }
    sqlite3_busy_timeout(db_, 5000);
    sqlite3_exec(db_, "PRAGMA query_only = 1", nullptr, nullptr, nullptr);
  }
  ~Source() { sqlite3_close_v2(db_); }
  Source(const Source&) = delete;
  Source& operator=(const Source&) = delete;

  [[nodiscard]] sqlite3* handle() const { return db_; }

 private:
  sqlite3* db_ = nullptr;
};

// The temporary copy and the files SQLite may leave beside it: all removed on the way out,
// except the copy itself once it has been renamed into place.
class TempCopy {
 public:
  TempCopy(const std::string& to, mode_t mode) {
    std::string pattern = to + ".tmp-XXXXXX";
    const int fd = ::mkstemp(pattern.data());
    if (fd < 0) {
      throw BackupError("cannot create a temporary file beside " + to + ": " +
                        errno_text(errno));
    }
    path_ = pattern;
    // mkstemp makes it 0600; the copy gets the source's permissions, so that whoever could
    // read the database can read its backup (and no one else).
    const int rc = ::fchmod(fd, mode);
    const int error = errno;
    ::close(fd);
    if (rc != 0) {
      remove_files(true);
      throw BackupError("cannot set the permissions of " + path_ + ": " + errno_text(error));
    }
  }
  ~TempCopy() { remove_files(!renamed_); }
  TempCopy(const TempCopy&) = delete;
  TempCopy& operator=(const TempCopy&) = delete;

  [[nodiscard]] const std::string& path() const { return path_; }
  void renamed() { renamed_ = true; }

 private:
  void remove_files(bool copy_too) const {
    std::error_code ec;
    if (copy_too) fs::remove(path_, ec);
    for (const char* suffix : {"-journal", "-wal", "-shm"}) fs::remove(path_ + suffix, ec);
  }

  std::string path_;
  bool renamed_ = false;
};

// Finishes the backup handle on every path out.
class BackupHandle {
 public:
  BackupHandle(Database& dest, sqlite3* source) {
    handle_ = sqlite3_backup_init(dest.handle(), "main", source, "main");
    if (!handle_) {
      throw BackupError(std::string("cannot start the backup: ") + sqlite3_errmsg(dest.handle()));
    }
  }
  ~BackupHandle() {
    if (handle_) sqlite3_backup_finish(handle_);
  }
  BackupHandle(const BackupHandle&) = delete;
  BackupHandle& operator=(const BackupHandle&) = delete;

  [[nodiscard]] sqlite3_backup* get() const { return handle_; }
  int finish() {
    const int rc = sqlite3_backup_finish(handle_);
    handle_ = nullptr;
    return rc;
  }

 private:
  sqlite3_backup* handle_ = nullptr;
};

void fsync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | (directory ? O_DIRECTORY : 0));
  if (fd < 0) throw BackupError("cannot open " + path + " to sync it: " + errno_text(errno));
  const int rc = ::fsync(fd);
  const int error = errno;
  ::close(fd);
  if (rc != 0) throw BackupError("cannot sync " + path + ": " + errno_text(error));
}

// Renames `from` over `to`; without `replace`, fails if `to` has appeared since it was checked
// (RENAME_NOREPLACE, or link + unlink where the file system lacks it).
void rename_into_place(const std::string& from, const std::string& to, bool replace) {
  const std::string exists = "destination " + to + " exists (--force replaces it)";
  if (replace) {
    if (::rename(from.c_str(), to.c_str()) != 0) {
      throw BackupError("cannot rename " + from + " to " + to + ": " + errno_text(errno));
    }
    return;
  }
  if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return;
  if (errno == EEXIST) throw BackupError(exists);
  if (errno != EINVAL && errno != ENOSYS) {
    throw BackupError("cannot rename " + from + " to " + to + ": " + errno_text(errno));
  }
  if (::link(from.c_str(), to.c_str()) != 0) {
    if (errno == EEXIST) throw BackupError(exists);
    throw BackupError("cannot link " + from + " to " + to + ": " + errno_text(errno));
  }
  ::unlink(from.c_str());
}

void check_paths(const std::string& from, const std::string& to, bool force) {
  std::error_code ec;
  const fs::file_status source = fs::status(from, ec);
  if (!fs::exists(source)) throw BackupError("source database " + from + " does not exist");
  if (!fs::is_regular_file(source)) {
    throw BackupError("source database " + from + " is not a regular file");
  }
  if (to.empty()) throw BackupError("the destination path is empty");
  const fs::file_status dest = fs::status(to, ec);
  if (fs::is_directory(dest)) {
    throw BackupError("destination " + to + " is a directory; give the path of the file to write");
  }
  if (fs::exists(dest)) {
    if (fs::equivalent(from, to, ec)) {
      throw BackupError("destination " + to + " is the source database itself");
    }
    if (!force) throw BackupError("destination " + to + " exists (--force replaces it)");
    if (!fs::is_regular_file(dest)) {
      throw BackupError("destination " + to + " is not a regular file");
    }
  }
  // SQLite applies a -wal file to the database beside it on open: a stale one next to a fresh
  // copy would be replayed into it, and a live one means a server has the file open.
  for (const char* suffix : {"-wal", "-shm"}) {
    if (fs::exists(to + suffix, ec)) {
      throw BackupError("destination " + to + " looks open by SQLite (" + to + suffix +
                        " exists): stop the process using it, or remove " + to + "-wal and " +
                        to + "-shm if none is");
    }
  }
  const fs::path parent = fs::path(to).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec)) {
    throw BackupError("the directory of destination " + to + " does not exist");
  }
}

std::int64_t query_int(const Database& db, const char* sql) {
  Statement s(db, sql);
  s.step();
  return s.column_int(0);
}

}  // namespace

BackupReport backup_database(const std::string& from, const std::string& to,
                             const BackupOptions& options) {
  const auto start = Clock::now();
  check_paths(from, to, options.force);

  struct stat source_stat {};
  if (::stat(from.c_str(), &source_stat) != 0) {
    throw BackupError("cannot stat source database " + from + ": " + errno_text(errno));
  }
  Source source(from);
  // Reading the schema proves it is a database before anything is created at the destination.
  if (sqlite3_exec(source.handle(), "SELECT count(*) FROM sqlite_schema", nullptr, nullptr,
                   nullptr) != SQLITE_OK) {
    throw BackupError("cannot read source database " + from + ": " +
                      sqlite3_errmsg(source.handle()));
  }

  BackupReport report;
  TempCopy temp(to, source_stat.st_mode & 0777);
  try {
    Database dest(temp.path());
    // The pages must land in the file that is renamed, not in a -wal beside it (which the
    // rename would leave behind); a WAL destination also refuses a source of another page size.
    dest.exec("PRAGMA journal_mode=DELETE");
    BackupHandle backup(dest, source.handle());

    int step_pages = options.pages_per_step > 0 ? options.pages_per_step : -1;
    int copied_before = 0;
    std::optional<Clock::time_point> busy_since;
    while (true) {
      const int rc = sqlite3_backup_step(backup.get(), step_pages);
      if (rc == SQLITE_BUSY || rc == SQLITE_LOCKED) {
        // In WAL mode a reader is rarely kept out (during a WAL reset, for instance), and the
        // busy handler has already waited: retry briefly until the timeout.
        const auto now = Clock::now();
        if (!busy_since) busy_since = now;
        if (now - *busy_since > options.busy_timeout) {
          throw BackupError("source database " + from + " stayed busy for " +
                            std::to_string(options.busy_timeout.count()) + " ms: " +
                            sqlite3_errstr(rc));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));  // retry interval
        continue;
      }
      busy_since.reset();
      if (rc != SQLITE_OK && rc != SQLITE_DONE) {
        throw BackupError("copying " + from + " to " + temp.path() + " failed: " +
                          sqlite3_errstr(rc));
      }
      ++report.steps;
      if (rc == SQLITE_DONE) break;
      const int page_count = sqlite3_backup_pagecount(backup.get());
      const int remaining = sqlite3_backup_remaining(backup.get());
      const int copied = page_count - remaining;
      // A restarted copy begins again at page 1, so it has copied no more than before.
      if (copied <= copied_before) {
        ++report.restarts;
        if (report.restarts >= options.max_restarts) step_pages = -1;
      }
      copied_before = copied;
      if (options.on_step) options.on_step(remaining, page_count);
    }
    if (const int rc = backup.finish(); rc != SQLITE_OK) {
      throw BackupError("finishing the copy of " + from + " failed: " + sqlite3_errstr(rc));
    }

    std::vector<std::string> problems;
    {
      Statement check(dest, "PRAGMA integrity_check");
      while (check.step() && problems.size() < 5) problems.push_back(check.column_text(0));
    }
    if (problems.size() != 1 || problems[0] != "ok") {
      std::string text;
      for (const std::string& p : problems) text += (text.empty() ? "" : "; ") + p;
      throw BackupError("the copy of " + from + " fails PRAGMA integrity_check (" + text +
                        "); check the source with sqlite3 " + from + " 'PRAGMA integrity_check'");
    }
    report.pages = query_int(dest, "PRAGMA page_count");
  } catch (const StoreError& e) {
    // The destination's connection (a full disk, say): the wrapper's message, with the file.
    throw BackupError("writing the copy " + temp.path() + " failed: " + e.what());
  }
  // The copy's header keeps the source's WAL flag, so SQLite may have used a -wal for the
  // check; closing the last connection folds it back into the file and deletes it.
  std::error_code ec;
  if (fs::exists(temp.path() + "-wal", ec) && fs::file_size(temp.path() + "-wal", ec) > 0) {
    throw BackupError("the copy " + temp.path() + " kept a non-empty -wal after closing");
  }
  fsync_path(temp.path(), false);
  report.bytes = static_cast<std::int64_t>(fs::file_size(temp.path(), ec));
  rename_into_place(temp.path(), to, options.force);
  temp.renamed();
  const fs::path parent = fs::path(to).parent_path();
  fsync_path(parent.empty() ? "." : parent.string(), true);
  report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return report;
}

}  // namespace smcsim::server
