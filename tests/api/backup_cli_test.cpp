// `smcsim backup` against a live server: copies taken while jobs with traces keep being
// committed open, pass integrity_check, and a second server started on each serves every job
// the copy holds. Also the refusals (an existing DEST, a missing source, usage errors) and the
// refusal of a URL as --db.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <set>
#include <thread>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;
using ::testing::Not;

/// The paper scenario: 5,001 samples, a 680 kB trace. From the second copy on the database
/// holds more than 1,024 pages (12 such jobs), so a backup takes several steps and commits
/// can land between them.
const char* const kTraceJob = R"({"name": "backup load"})";

struct RunResult {
  int exit_code = -1;  ///< 128 + signal if killed
  std::string out;
  std::string err;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Runs the smcsim binary with `args` in `cwd`, with `env` added, and waits for it (killed
/// after 120 s). posix_spawn, not fork: a thread of the test may be inside malloc, and the
/// child must not allocate before exec.
RunResult run_smcsim(const std::vector<std::string>& args, const std::string& cwd,
                     const std::map<std::string, std::string>& env = {}) {
  const std::string out_path = cwd + "/.run-stdout";
  const std::string err_path = cwd + "/.run-stderr";
  std::vector<std::string> argv_storage{SMCSIM_BINARY};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_storage;
  for (char** e = environ; *e; ++e) {
    const std::string entry = *e;
    if (!env.count(entry.substr(0, entry.find('=')))) env_storage.push_back(entry);
  }
  for (const auto& [name, value] : env) env_storage.push_back(name + "=" + value);
  std::vector<char*> envp;
  for (std::string& e : env_storage) envp.push_back(e.data());
  envp.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());
  pid_t pid = -1;
  const int spawned = ::posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) throw std::runtime_error("posix_spawn " + argv_storage[0] + " failed");
  int status = 0;
  const bool exited = wait_until(
      [&] { return ::waitpid(pid, &status, WNOHANG) == pid; }, std::chrono::seconds(120));
  if (!exited) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
  }
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_file(out_path);
  r.err = read_file(err_path);
  fs::remove(out_path);
  fs::remove(err_path);
  return r;
}

/// A copy as SQLite sees it, read-only and without the server's code.
struct CopyContents {
  std::string integrity;
  std::set<std::string> succeeded;  ///< ids of the jobs the copy holds as succeeded
  std::size_t jobs = 0;
};

CopyContents inspect(const std::string& path) {
  CopyContents c;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    c.integrity = std::string("cannot open: ") + (db ? sqlite3_errmsg(db) : "out of memory");
    sqlite3_close(db);
    return c;
  }
  const auto each_row = [db](const char* sql, const std::function<void(sqlite3_stmt*)>& row) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db, sql, -1, &stmt, nullptr) != SQLITE_OK) {
      ADD_FAILURE() << sql << ": " << sqlite3_errmsg(db);
      return;
    }
    while (sqlite3_step(stmt) == SQLITE_ROW) row(stmt);
    sqlite3_finalize(stmt);
  };
  const auto text = [](sqlite3_stmt* stmt, int column) {
    const auto* p = sqlite3_column_text(stmt, column);
    return p ? std::string(reinterpret_cast<const char*>(p)) : std::string();
  };
  each_row("PRAGMA integrity_check", [&](sqlite3_stmt* s) { c.integrity += text(s, 0); });
  each_row("SELECT id, status FROM jobs", [&](sqlite3_stmt* s) {
    ++c.jobs;
    if (text(s, 1) == "succeeded") c.succeeded.insert(text(s, 0));
  });
  sqlite3_close(db);
  return c;
}

/// Posts kTraceJob in a loop from its own thread, keeping `depth` jobs in flight, and
/// remembers which succeeded (only once the server has said so).
class JobStream {
 public:
  JobStream(int port, std::size_t depth) : port_(port), thread_([this, depth] { run(depth); }) {}
  ~JobStream() { stop(); }
  JobStream(const JobStream&) = delete;
  JobStream& operator=(const JobStream&) = delete;

  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  [[nodiscard]] std::vector<std::string> succeeded() const {
    std::lock_guard lock(mutex_);
    return succeeded_;
  }
  [[nodiscard]] std::vector<std::string> problems() const {
    std::lock_guard lock(mutex_);
    return problems_;
  }

 private:
  void run(std::size_t depth) {
    std::deque<std::string> in_flight;
    while (!stop_ || !in_flight.empty()) {
      if (!stop_ && in_flight.size() < depth) {
        const HttpResponse r = post_job(port_, kTraceJob);
        if (r.status == 202) {
          in_flight.push_back(body_json(r).value("id", ""));
        } else {
          note("POST answered " + std::to_string(r.status) + ": " + r.body);
        }
        continue;
      }
      const json job = wait_for(port_, in_flight.front());
      const std::string status = job.is_object() ? job.value("status", "") : "";
      std::lock_guard lock(mutex_);
      if (status == "succeeded") {
        succeeded_.push_back(in_flight.front());
      } else {
        problems_.push_back("job " + in_flight.front() + " ended '" + status + "': " + job.dump());
      }
      in_flight.pop_front();
    }
  }
  void note(const std::string& problem) {
    std::lock_guard lock(mutex_);
    problems_.push_back(problem);
  }

  int port_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  std::vector<std::string> succeeded_;
  std::vector<std::string> problems_;
  std::thread thread_;  // last: starts once the members above exist
};

TEST(BackupCli, CopiesTakenUnderLoadOpenPassTheCheckAndServeEveryJobTheyHold) {
  TempDir dir;
  const std::string live = dir.file("live.db");
  ServerProcess server({"--db", live, "--workers", "2"});
  JobStream stream(server.port(), 4);

  constexpr int kCopies = 4;
  std::vector<CopyContents> copies;
  for (int n = 0; n < kCopies; ++n) {
    // More jobs between two copies, so that each copy holds more than the one before.
    const std::size_t want = static_cast<std::size_t>(n + 1) * 6;
    ASSERT_TRUE(wait_until([&] { return stream.succeeded().size() >= want; },
                           std::chrono::seconds(180)))
        << "only " << stream.succeeded().size() << " jobs succeeded";
    // Succeeded before the backup began: committed, so in the copy whatever it snapshots.
    const std::vector<std::string> before = stream.succeeded();
    const std::string copy = dir.file("copy-" + std::to_string(n) + ".db");
    const RunResult r = run_smcsim({"backup", "--db", live, copy}, dir.path());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_THAT(r.out, HasSubstr(" pages, "));
    EXPECT_THAT(r.out, HasSubstr(" bytes, "));
    EXPECT_THAT(r.out, HasSubstr("integrity_check ok"));
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
    EXPECT_TRUE(r.err.empty()) << r.err;
    std::cout << r.out;  // with its restarts, if commits landed between steps

    CopyContents contents = inspect(copy);
    EXPECT_EQ(contents.integrity, "ok") << copy;
    for (const std::string& id : before) {
      EXPECT_TRUE(contents.succeeded.count(id)) << id << " succeeded before copy " << n;
    }
    if (!copies.empty()) {
      EXPECT_GT(contents.succeeded.size(), copies.back().succeeded.size());
    }
    copies.push_back(std::move(contents));
  }
  // The live server went on committing while and after the copies were taken.
  const std::size_t at_last_copy = stream.succeeded().size();
  ASSERT_TRUE(wait_until([&] { return stream.succeeded().size() > at_last_copy + 2; }));
  stream.stop();
  for (const std::string& problem : stream.problems()) ADD_FAILURE() << problem;
  EXPECT_EQ(http(server.port(), "GET", "/readyz").status, 200);

  for (int n = 0; n < kCopies; ++n) {
    const std::string copy = dir.file("copy-" + std::to_string(n) + ".db");
    ServerProcess restored({"--db", copy, "--workers", "1"});
    for (const std::string& id : copies[static_cast<std::size_t>(n)].succeeded) {
      const HttpResponse job = http(restored.port(), "GET", "/v1/jobs/" + id);
      ASSERT_EQ(job.status, 200) << copy << " " << id << ": " << job.body;
      EXPECT_EQ(body_json(job)["status"], "succeeded") << job.body;
      const HttpResponse trace =
          http(restored.port(), "GET", "/v1/jobs/" + id + "/trace?channels=t,q1,tau1");
      ASSERT_EQ(trace.status, 200) << copy << " " << id << ": " << trace.body;
      const json t = body_json(trace);
      EXPECT_EQ(t["samples"], 5001) << id;
      EXPECT_EQ(t["channels"]["t"].size(), 5001u) << id;
      EXPECT_EQ(t["channels"]["t"].back(), 5.0) << id;
    }
  }
}

TEST(BackupCli, RefusesAnExistingDestinationUnlessForced) {
  TempDir dir;
  const std::string live = dir.file("live.db");
  {
    ServerProcess server({"--db", live});
    EXPECT_EQ(wait_for(server.port(), submit(server.port(), kQuickJob))["status"], "succeeded");
  }
  const std::string dest = dir.file("backup.db");
  { std::ofstream(dest) << "last week's backup"; }
  const RunResult refused = run_smcsim({"backup", "--db", live, dest}, dir.path());
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_THAT(refused.err, HasSubstr("destination " + dest + " exists (--force replaces it)"));
  EXPECT_EQ(read_file(dest), "last week's backup");

  const RunResult forced = run_smcsim({"backup", "--force", "--db", live, dest}, dir.path());
  EXPECT_EQ(forced.exit_code, 0) << forced.err;
  const CopyContents contents = inspect(dest);
  EXPECT_EQ(contents.integrity, "ok");
  EXPECT_EQ(contents.succeeded.size(), 1u);
}

TEST(BackupCli, AMissingSourceFailsWithItsPathAndCreatesNothing) {
  TempDir dir;
  const RunResult r = run_smcsim({"backup", "--db", "missing.db", "out.db"}, dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("smcsim backup: source database missing.db does not exist"));
  EXPECT_TRUE(r.out.empty());
  EXPECT_TRUE(fs::is_empty(dir.path()));
  // The default --db is the server's, ./data/smcsim.db: not created either.
  const RunResult by_default = run_smcsim({"backup", "out.db"}, dir.path());
  EXPECT_EQ(by_default.exit_code, 1);
  EXPECT_THAT(by_default.err, HasSubstr("./data/smcsim.db does not exist"));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(BackupCli, UsageErrorsExitTwoAndHelpDocumentsTheSubcommand) {
  TempDir dir;
  const RunResult no_dest = run_smcsim({"backup", "--db", "x.db"}, dir.path());
  EXPECT_EQ(no_dest.exit_code, 2);
  EXPECT_THAT(no_dest.err, HasSubstr("missing DEST"));
  const RunResult bogus = run_smcsim({"backup", "--bogus", "x.db"}, dir.path());
  EXPECT_EQ(bogus.exit_code, 2);
  EXPECT_THAT(bogus.err, HasSubstr("--bogus"));

  const RunResult help = run_smcsim({"backup", "--help"}, dir.path());
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("Usage: smcsim backup [--db PATH] [--force] DEST"));
  EXPECT_THAT(help.out, HasSubstr("integrity_check"));
  const RunResult main_help = run_smcsim({"--help"}, dir.path());
  EXPECT_EQ(main_help.exit_code, 0);
  EXPECT_THAT(main_help.out, HasSubstr("smcsim backup [--db PATH] [--force] DEST"));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(BackupCli, AForeignUrlOrAPostgresqlBackupIsRefusedAndNoFolderNamedAfterItsSchemeAppears) {
  TempDir dir;
  for (const auto& [args, says] :
       {std::pair{std::vector<std::string>{"--port", "0", "--db=sqlite://data/x.db"},
                  "is not a database smcsim can use"},
        std::pair{std::vector<std::string>{"backup", "--db", "postgresql://h/db", "out.db"},
                  "with pg_dump"}}) {
    const RunResult r = run_smcsim(args, dir.path());
    EXPECT_EQ(r.exit_code, 2) << ::testing::PrintToString(args);
    EXPECT_THAT(r.err, HasSubstr(says));
  }
  // A PostgreSQL database that does not answer (nothing listens on loopback port 1): the
  // server says so and exits, leaving no folder named after the scheme.
  const RunResult unreachable = run_smcsim(
      {"--port", "0"}, dir.path(),
      {{"SMCSIM_DB", "postgresql://smcsim:hunter2@127.0.0.1:1/smcsim?connect_timeout=5"}});
  EXPECT_EQ(unreachable.exit_code, 1);
  EXPECT_THAT(unreachable.err, HasSubstr("PostgreSQL: cannot connect to "
                                         "postgresql://smcsim:***@127.0.0.1:1/smcsim"));
  EXPECT_THAT(unreachable.err, Not(HasSubstr("hunter2")));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

}  // namespace
}  // namespace smcsim::testing
