#pragma once
// RAII over libpq (PostgreSQL's C client): a connection, a result, a parameter, a transaction,
// and a small pool of connections. Only store/pg_*.cpp include it.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "store/store.hpp"  // StoreError

struct pg_conn;
struct pg_result;

namespace smcsim::server {

/// One statement parameter ($1, $2, ...): text, NULL, or raw bytes for a bytea column.
class PgParam {
 public:
  PgParam(const std::string& text) : view_(text) {}  // NOLINT: implicit by design
  PgParam(const char* text) : view_(text) {}         // NOLINT
  PgParam(std::int64_t value) : owned_(std::to_string(value)), is_owned_(true) {}  // NOLINT
  PgParam(int value) : PgParam(static_cast<std::int64_t>(value)) {}                 // NOLINT
  /// The shortest text that reads back as `value` (a double precision column).
  PgParam(double value);  // NOLINT
  PgParam(const std::optional<std::string>& text)  // NOLINT
      : view_(text ? std::string_view(*text) : std::string_view()), null_(!text) {}
  /// Raw bytes, sent in binary format (bytea).
  static PgParam bytes(std::string_view data) {
    PgParam p{std::string_view(data)};
    p.binary_ = true;
    return p;
  }
  static PgParam boolean(bool value) { return PgParam(value ? "t" : "f"); }

  [[nodiscard]] const char* data() const {
    if (null_) return nullptr;
    return is_owned_ ? owned_.c_str() : view_.data();
  }
  [[nodiscard]] int length() const {
    return static_cast<int>(is_owned_ ? owned_.size() : view_.size());
  }
  [[nodiscard]] bool binary() const { return binary_; }

 private:
  explicit PgParam(std::string_view data) : view_(data) {}
  std::string_view view_;
  std::string owned_;
  bool is_owned_ = false;
  bool null_ = false;
  bool binary_ = false;
};

/// The rows of one statement. Columns are read by 0-based index.
class PgResult {
 public:
  explicit PgResult(pg_result* r) : r_(r) {}
  ~PgResult();
  PgResult(PgResult&& other) noexcept : r_(other.r_) { other.r_ = nullptr; }
  PgResult& operator=(PgResult&&) = delete;
  PgResult(const PgResult&) = delete;

  [[nodiscard]] int rows() const;
  /// Rows an INSERT, UPDATE or DELETE changed.
  [[nodiscard]] std::int64_t affected() const;
  [[nodiscard]] bool is_null(int row, int column) const;
  [[nodiscard]] std::string text(int row, int column) const;
  [[nodiscard]] std::optional<std::string> optional_text(int row, int column) const;
  [[nodiscard]] std::int64_t int64(int row, int column) const;
  [[nodiscard]] std::optional<double> optional_real(int row, int column) const;
  [[nodiscard]] bool boolean(int row, int column) const;
  /// A bytea column of a text-format result (PostgreSQL's hex form), decoded.
  [[nodiscard]] std::string bytea(int row, int column) const;
  /// Any column of a binary-format result: its bytes as sent.
  [[nodiscard]] std::string_view raw(int row, int column) const;

 private:
  pg_result* r_;
};

/// Owning handle of one PostgreSQL connection. Every statement is prepared once per connection
/// and kept (keyed by its text): parsing and planning cost more than the short statements of a
/// job's and a point's path take to run. Not thread-safe: PgPool hands it to one thread.
class PgConnection {
 public:
  /// `conninfo`: a libpq connection string or URI (postgresql://...). Throws StoreError when
  /// the server cannot be reached; the message never repeats a password.
  explicit PgConnection(const std::string& conninfo);
  ~PgConnection();
  PgConnection(const PgConnection&) = delete;
  PgConnection& operator=(const PgConnection&) = delete;

  /// Runs `sql` with parameters $1.. (text; PgParam::bytes binary). `binary_result`: every column
  /// comes back in binary format (PgResult::raw), for bytea read whole. Throws StoreError.
  PgResult exec(const std::string& sql, std::initializer_list<PgParam> params = {},
                bool binary_result = false);
  /// Statements without parameters, several at once (a migration); not prepared.
  void script(const std::string& sql);
  /// The connection broke (the server restarted, the network failed): drop it.
  [[nodiscard]] bool broken() const;
  /// A notification of a channel this connection LISTENs on.
  struct Notification {
    std::string channel;
    std::string payload;
  };
  /// Waits up to `timeout` for notifications and returns those that arrived (none on a
  /// timeout). Throws StoreError when the connection broke.
  std::vector<Notification> wait_for_notifications(std::chrono::milliseconds timeout);

 private:
  PgResult run(const std::string& sql, const PgParam* params, std::size_t count,
               bool binary_result);
  pg_conn* conn_ = nullptr;
  std::unordered_map<std::string, std::string> prepared_;  // sql -> statement name
};

/// A claim's token: 128 random bits in hex, unique across the threads and nodes of a database
/// (a claim retried after a commit unheard of finds the rows it took by it).
std::string claim_token();

/// BEGIN ... COMMIT on one connection, rolled back when not committed.
class PgTransaction {
 public:
  explicit PgTransaction(PgConnection& c) : c_(c) { c_.script("BEGIN"); }
  ~PgTransaction();
  PgTransaction(const PgTransaction&) = delete;
  PgTransaction& operator=(const PgTransaction&) = delete;
  void commit() {
    c_.script("COMMIT");
    done_ = true;
  }

 private:
  PgConnection& c_;
  bool done_ = false;
};

/// Up to `max` connections to one database, opened on demand and reused. A connection that
/// broke is dropped when it comes back, so the next acquire() connects afresh (a database that
/// restarted is reconnected to without restarting the node).
class PgPool {
 public:
  PgPool(std::string conninfo, int max);

  class Lease {
   public:
    Lease(PgPool& pool, std::unique_ptr<PgConnection> c) : pool_(pool), c_(std::move(c)) {}
    ~Lease() { pool_.release(std::move(c_)); }
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    PgConnection* operator->() const { return c_.get(); }
    PgConnection& operator*() const { return *c_; }
    /// Closes the connection instead of giving it back (its session holds what it must not
    /// pass on, such as a lock that could not be let go).
    void discard() { c_.reset(); }

   private:
    PgPool& pool_;
    std::unique_ptr<PgConnection> c_;
  };

  /// A connection of this pool; waits while all `max` are in use. Throws StoreError when a new
  /// connection cannot be made.
  Lease acquire();

 private:
  void release(std::unique_ptr<PgConnection> c);
  const std::string conninfo_;
  const int max_;
  std::mutex mutex_;
  std::condition_variable freed_;
  std::vector<std::unique_ptr<PgConnection>> idle_;
  int open_ = 0;  // connections in use or idle
};

}  // namespace smcsim::server
