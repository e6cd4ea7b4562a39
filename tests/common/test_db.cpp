#include "test_db.hpp"

#include <sqlite3.h>
#include <stdio.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <utility>

namespace smcsim::testing {
namespace {

struct PgTestCluster {
  std::string host;
  std::string port;
};

// SMCSIM_TEST_PG=<socketdir>:<port>, or nullopt for SQLite.
std::optional<PgTestCluster> pg_test_cluster() {
  const char* pg = std::getenv("SMCSIM_TEST_PG");
  if (pg == nullptr || *pg == '\0') return std::nullopt;
  const std::string spec = pg;
  const auto colon = spec.rfind(':');
  if (colon == std::string::npos) {
    throw std::runtime_error("SMCSIM_TEST_PG must be <socketdir>:<port>, not '" + spec + "'");
  }
  return PgTestCluster{spec.substr(0, colon), spec.substr(colon + 1)};
}

// Runs psql on database `db` of the test cluster; returns its exit status and output.
std::pair<int, std::string> psql(const PgTestCluster& pg, const std::string& db,
                                 const std::string& sql) {
  const std::string command = "/usr/bin/psql -X -q -At -v ON_ERROR_STOP=1 -h '" + pg.host +
                              "' -p '" + pg.port + "' -U postgres -d '" + db + "' -c \"" + sql +
                              "\" 2>&1";
  FILE* out = ::popen(command.c_str(), "r");
  if (out == nullptr) throw std::runtime_error("popen failed: " + command);
  std::string printed;
  char buffer[512];
  while (const std::size_t n = std::fread(buffer, 1, sizeof buffer, out)) printed.append(buffer, n);
  return {::pclose(out), printed};
}

// The test database's name in a test_db() URL.
std::string pg_database_of(const std::string& url) {
  const auto start = url.find(":///") + 4;
  return url.substr(start, url.find('?') - start);
}

}  // namespace

std::string integrity_check(const std::string& path) {
  const std::string db = test_db(path);
  if (const auto pg = pg_test_cluster()) {
    const auto [status, out] = psql(
        *pg, pg_database_of(db),
        "SET client_min_messages = warning; CREATE EXTENSION IF NOT EXISTS amcheck; "
        "SELECT count(bt_index_check(c.oid, true)) "
        "FROM pg_index i JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am a ON a.oid = "
        "c.relam WHERE a.amname = 'btree' AND c.relnamespace = 'public'::regnamespace");
    // At least the jobs' and sweeps' keys were checked, or the check saw no schema at all.
    if (status != 0 || out.find_first_not_of("0123456789\n") != std::string::npos) return out;
    return std::stoi(out) >= 4 ? "ok" : "amcheck found " + out + " indexes";
  }
  sqlite3* handle = nullptr;
  if (sqlite3_open_v2(path.c_str(), &handle, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(handle);
    return "cannot open";
  }
  std::string result;
  sqlite3_exec(
      handle, "PRAGMA integrity_check",
      [](void* out, int, char** values, char**) {
        *static_cast<std::string*>(out) += values[0] ? values[0] : "";
        return 0;
      },
      &result, nullptr);
  sqlite3_close(handle);
  return result;
}

std::string test_db(const std::string& path) {
  const auto pg = pg_test_cluster();
  if (!pg || path.find("://") != std::string::npos) return path;
  const std::string& host = pg->host;
  const std::string& port = pg->port;
  std::uint64_t hash = 14695981039346656037ULL;  // 64-bit FNV-1a
  for (const char c : std::filesystem::absolute(path).lexically_normal().string()) {
    hash = (hash ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
  }
  char name[20];
  std::snprintf(name, sizeof name, "t_%016llx", static_cast<unsigned long long>(hash));

  static std::mutex mutex;
  static std::set<std::string> created;  // by this process: no psql for each restart
  const std::lock_guard lock(mutex);
  if (!created.contains(name)) {
    const auto [status, printed] = psql(*pg, "postgres", "CREATE DATABASE " + std::string(name));
    if (status != 0 && printed.find("already exists") == std::string::npos) {
      throw std::runtime_error("cannot create the test database " + std::string(name) + ": " +
                               printed);
    }
    created.insert(name);
  }
  return "postgresql:///" + std::string(name) + "?host=" + host + "&port=" + port +
         "&user=postgres";
}

}  // namespace smcsim::testing
