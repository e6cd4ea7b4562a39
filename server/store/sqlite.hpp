#pragma once

#include <cstdint>
#include <memory>
#include <unordered_map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "store/store.hpp"  // StoreError

struct sqlite3;
struct sqlite3_stmt;

namespace smcsim::server {

/// Owning handle of one SQLite connection (WAL, busy_timeout, foreign keys on).
class Database {
 public:
  explicit Database(const std::string& path);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  void exec(const std::string& sql);
  /// Caps the database file at about `bytes` (PRAGMA max_page_count); 0 leaves it unlimited.
  /// Writes beyond it fail with StoreError::full(), as on a full disk.
  void limit_size(std::uint64_t bytes);
  /// Rows changed by the last INSERT, UPDATE or DELETE on this connection.
  [[nodiscard]] std::int64_t changes() const;
  /// True inside BEGIN ... COMMIT (not in autocommit mode).
  [[nodiscard]] bool in_transaction() const;
  [[nodiscard]] sqlite3* handle() const { return db_; }

 private:
  sqlite3* db_ = nullptr;
};

/// A prepared statement; bind by 1-based index, step, read columns.
class Statement {
 public:
  Statement(const Database& db, std::string_view sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view text);
  Statement& bind_blob(int index, const void* data, std::size_t bytes);
  Statement& bind_null(int index);
  /// The text, or NULL when empty.
  Statement& bind_optional(int index, const std::optional<std::string>& text);
  /// true while a row is available; false when done.
  bool step();
  void reset();

  [[nodiscard]] bool is_null(int column) const;
  [[nodiscard]] std::int64_t column_int(int column) const;
  [[nodiscard]] double column_double(int column) const;
  [[nodiscard]] std::string column_text(int column) const;
  /// nullopt for NULL.
  [[nodiscard]] std::optional<std::string> column_optional_text(int column) const;
  [[nodiscard]] std::string_view column_blob(int column) const;

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

/// Prepared statements of one connection kept for reuse, keyed by the address of their SQL (a
/// string literal): preparing costs more than running the short statements a sweep point's
/// claim and finish need. Guarded like its connection (not thread-safe).
class StatementCache {
 public:
  explicit StatementCache(const Database& db) : db_(db) {}

  /// A statement borrowed from the cache, reset (bindings cleared, locks released) when the
  /// lease ends, so a cached statement never holds a transaction open between uses.
  class Lease {
   public:
    explicit Lease(Statement& s) : s_(s) {}
    ~Lease() { s_.reset(); }
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    Statement* operator->() const { return &s_; }
    Statement& operator*() const { return s_; }

   private:
    Statement& s_;
  };

  Lease get(const char* sql);

 private:
  const Database& db_;
  std::unordered_map<const char*, std::unique_ptr<Statement>> statements_;
};

/// BEGIN IMMEDIATE ... COMMIT, rolled back if not committed.
class Transaction {
 public:
  explicit Transaction(Database& db);
  /// The same with BEGIN, COMMIT and ROLLBACK prepared once in `statements` (of `db`), for the
  /// transactions a running server takes (every job's insert and result, every point pair's):
  /// parsed by sqlite3_exec each time, they were 4 % of BM_Study's CPU. The migrations, which
  /// change the schema under the cache, use the constructor above.
  Transaction(Database& db, StatementCache& statements);
  ~Transaction();
  void commit();

 private:
  void run(const char* sql);

  Database& db_;
  StatementCache* statements_ = nullptr;
  bool done_ = false;
};

}  // namespace smcsim::server
