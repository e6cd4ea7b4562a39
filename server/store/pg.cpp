#include "store/pg.hpp"

#include <libpq-fe.h>

#include <charconv>
#include <cstdlib>
#include <cstring>
#include <cerrno>
#include <cstdio>
#include <iterator>
#include <random>

#include <poll.h>

namespace smcsim::server {
namespace {

// SQLSTATE class 53, disk_full: what SQLite's SQLITE_FULL is to the SQLite store (a 507).
constexpr const char* kDiskFull = "53100";

std::string trimmed(const char* message) {
  std::string s = message != nullptr ? message : "";
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

}  // namespace

PgResult::~PgResult() {
  if (r_ != nullptr) PQclear(r_);
}

int PgResult::rows() const { return PQntuples(r_); }

std::int64_t PgResult::affected() const {
  const char* n = PQcmdTuples(r_);
  return (n == nullptr || *n == '\0') ? 0 : std::strtoll(n, nullptr, 10);
}

bool PgResult::is_null(int row, int column) const { return PQgetisnull(r_, row, column) != 0; }

std::string PgResult::text(int row, int column) const {
  return {PQgetvalue(r_, row, column), static_cast<std::size_t>(PQgetlength(r_, row, column))};
}

std::optional<std::string> PgResult::optional_text(int row, int column) const {
  if (is_null(row, column)) return std::nullopt;
  return text(row, column);
}

std::int64_t PgResult::int64(int row, int column) const {
  return std::strtoll(PQgetvalue(r_, row, column), nullptr, 10);
}

std::optional<double> PgResult::optional_real(int row, int column) const {
  if (is_null(row, column)) return std::nullopt;
  // float8's text (extra_float_digits 1, PostgreSQL 12 on) is the shortest that reads back.
  return std::strtod(PQgetvalue(r_, row, column), nullptr);
}

PgParam::PgParam(double value) : is_owned_(true) {
  char text[32];
  const auto end = std::to_chars(std::begin(text), std::end(text), value).ptr;
  owned_.assign(text, end);
}

bool PgResult::boolean(int row, int column) const {
  return PQgetvalue(r_, row, column)[0] == 't';
}

std::string PgResult::bytea(int row, int column) const {
  std::size_t length = 0;
  unsigned char* bytes = PQunescapeBytea(
      reinterpret_cast<const unsigned char*>(PQgetvalue(r_, row, column)), &length);
  if (bytes == nullptr) throw StoreError("PostgreSQL: a bytea value does not decode");
  std::string out(reinterpret_cast<const char*>(bytes), length);
  PQfreemem(bytes);
  return out;
}

std::string_view PgResult::raw(int row, int column) const {
  return {PQgetvalue(r_, row, column), static_cast<std::size_t>(PQgetlength(r_, row, column))};
}

PgConnection::PgConnection(const std::string& conninfo) : conn_(PQconnectdb(conninfo.c_str())) {
  if (conn_ == nullptr) throw StoreError("PostgreSQL: out of memory opening a connection");
  if (PQstatus(conn_) != CONNECTION_OK) {
    // libpq's message names the host and the reason, never the password.
    const std::string message = trimmed(PQerrorMessage(conn_));
    PQfinish(conn_);
    conn_ = nullptr;
    throw StoreError("PostgreSQL: cannot connect to " + redact_db_url(conninfo) + ": " + message,
                     false, true);
  }
  // Timestamps are kept as RFC 3339 text, as on SQLite; the session's own settings must not
  // change what a statement means.
  // READ COMMITTED whatever the database's default: statements that wait for a lock
  // (smcsim_admit_job, claims) must see what the lock's last holder committed.
  script(
      "SET client_min_messages = warning; SET TIME ZONE 'UTC'; "
      "SET default_transaction_isolation = 'read committed'");
}

PgConnection::~PgConnection() {
  if (conn_ != nullptr) PQfinish(conn_);
}

bool PgConnection::broken() const { return PQstatus(conn_) != CONNECTION_OK; }

std::vector<PgConnection::Notification> PgConnection::wait_for_notifications(
    std::chrono::milliseconds timeout) {
  const int socket = PQsocket(conn_);
  if (socket < 0) throw StoreError("PostgreSQL: the connection has no socket", false, true);
  pollfd fd{socket, POLLIN, 0};
  const int ready = ::poll(&fd, 1, static_cast<int>(timeout.count()));
  if (ready < 0 && errno != EINTR) {
    throw StoreError(std::string("poll: ") + std::strerror(errno), false, true);
  }
  if (ready > 0 && PQconsumeInput(conn_) == 0) {
    throw StoreError("PostgreSQL: " + trimmed(PQerrorMessage(conn_)), false, true);
  }
  std::vector<Notification> got;
  while (PGnotify* n = PQnotifies(conn_)) {
    got.push_back({n->relname, n->extra != nullptr ? n->extra : ""});
    PQfreemem(n);
  }
  return got;
}

std::string claim_token() {
  thread_local std::mt19937_64 bits{std::random_device{}()};
  char text[33];
  std::snprintf(text, sizeof text, "%016llx%016llx", static_cast<unsigned long long>(bits()),
                static_cast<unsigned long long>(bits()));
  return text;
}

// Throws for anything but a command or rows: the server's message, its SQLSTATE deciding
// StoreError::full().
static void check(PGresult* r, pg_conn* conn) {
  const ExecStatusType status = PQresultStatus(r);
  if (status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK) return;
  const char* state = r != nullptr ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : nullptr;
  const bool full = state != nullptr && std::strcmp(state, kDiskFull) == 0;
  // A lost connection, class 08 (connection exception) or 57P0x (the server shutting down or
  // restarting): the statement did not run, or committed without our hearing of it.
  const bool unreachable =
      PQstatus(conn) != CONNECTION_OK ||
      (state != nullptr && (std::strncmp(state, "08", 2) == 0 || std::strncmp(state, "57P0", 4) == 0));
  std::string message =
      trimmed(r != nullptr ? PQresultErrorMessage(r) : PQerrorMessage(conn));
  if (message.empty()) message = trimmed(PQerrorMessage(conn));
  if (r != nullptr) PQclear(r);
  throw StoreError("PostgreSQL: " + message, full, unreachable);
}

void PgConnection::script(const std::string& sql) {
  PGresult* r = PQexec(conn_, sql.c_str());
  check(r, conn_);
  PQclear(r);
}

PgResult PgConnection::exec(const std::string& sql, std::initializer_list<PgParam> params,
                            bool binary_result) {
  return run(sql, params.begin(), params.size(), binary_result);
}

PgResult PgConnection::run(const std::string& sql, const PgParam* params, std::size_t count,
                           bool binary_result) {
  auto name = prepared_.find(sql);
  if (name == prepared_.end()) {
    // The server infers each parameter's type from its use in the statement.
    const std::string id = "s" + std::to_string(prepared_.size());
    PGresult* r = PQprepare(conn_, id.c_str(), sql.c_str(), 0, nullptr);
    check(r, conn_);
    PQclear(r);
    name = prepared_.emplace(sql, id).first;
  }
  std::vector<const char*> values(count);
  std::vector<int> lengths(count);
  std::vector<int> formats(count);
  for (std::size_t i = 0; i < count; ++i) {
    values[i] = params[i].data();
    lengths[i] = params[i].length();
    formats[i] = params[i].binary() ? 1 : 0;
  }
  PGresult* r = PQexecPrepared(conn_, name->second.c_str(), static_cast<int>(count),
                               values.data(), lengths.data(), formats.data(),
                               binary_result ? 1 : 0);
  check(r, conn_);
  return PgResult(r);
}

PgTransaction::~PgTransaction() {
  if (done_) return;
  try {
    c_.script("ROLLBACK");
  } catch (const StoreError&) {
    // A broken connection has no transaction left to roll back; the pool drops it.
  }
}

PgPool::PgPool(std::string conninfo, int max) : conninfo_(std::move(conninfo)), max_(max) {}

PgPool::Lease PgPool::acquire() {
  std::unique_lock lock(mutex_);
  freed_.wait(lock, [&] { return !idle_.empty() || open_ < max_; });
  if (!idle_.empty()) {
    std::unique_ptr<PgConnection> c = std::move(idle_.back());
    idle_.pop_back();
    return Lease(*this, std::move(c));
  }
  ++open_;
  lock.unlock();
  try {
    return Lease(*this, std::make_unique<PgConnection>(conninfo_));
  } catch (...) {
    lock.lock();
    --open_;
    freed_.notify_one();
    throw;
  }
}

void PgPool::release(std::unique_ptr<PgConnection> c) {
  {
    std::lock_guard lock(mutex_);
    if (c && !c->broken()) {
      idle_.push_back(std::move(c));
    } else {
      --open_;
    }
  }
  freed_.notify_one();
}

}  // namespace smcsim::server
