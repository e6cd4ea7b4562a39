#include "store/store.hpp"

#include <regex>

#include "store/pg_store.hpp"
#include "store/sqlite_store.hpp"

namespace smcsim::server {

namespace {
thread_local bool patient = false;
}  // namespace

void wait_out_outages_on_this_thread() { patient = true; }
bool waits_out_outages() { return patient; }

std::map<std::string, std::int64_t> zero_status_counts() {
  return {{kQueued, 0}, {kRunning, 0}, {kSucceeded, 0}, {kFailed, 0}, {kCanceled, 0}};
}

std::optional<PointRecord> Store::point(const std::string& sweep_id, std::int64_t n) {
  std::vector<PointRecord> one = points(sweep_id, n, 1);
  if (one.empty() || one.front().n != n) return std::nullopt;
  return one.front();
}

bool is_postgres_url(const std::string& db) {
  return db.rfind("postgresql://", 0) == 0 || db.rfind("postgres://", 0) == 0;
}

std::string redact_db_url(const std::string& db) {
  // scheme://user:password@host -> scheme://user:***@host; password=... in a query or a
  // key=value connection string -> password=***.
  static const std::regex user_password(R"(^([A-Za-z][A-Za-z0-9+.-]*://[^:/@?#]*):[^@/?#]*@)");
  static const std::regex password_param(R"((^|[?&\s])password=[^&\s]*)");
  std::string out = std::regex_replace(db, user_password, "$1:***@");
  return std::regex_replace(out, password_param, "$1password=***");
}

std::unique_ptr<Store> open_store(const std::string& db, const StoreOptions& options) {
  // Config has refused any other URL (scheme://) already: what is not PostgreSQL's is a path.
  if (is_postgres_url(db)) {
    if (options.max_bytes > 0) {
      throw StoreError("a size cap (--max-db-mb) applies to a SQLite database only");
    }
    return std::make_unique<PgStore>(db, options.trace_retention_bytes, options.lease);
  }
  return std::make_unique<SqliteStore>(db, options.max_bytes, options.trace_retention_bytes,
                                       options.lease);
}

}  // namespace smcsim::server
