#pragma once
// The database a test runs on: a SQLite file, or, in the Pg.* runs (SMCSIM_TEST_PG set by the
// ctest fixture smcsim_pg), a database of a throwaway PostgreSQL cluster. Tests name a file
// path either way and never learn which backend they have.

#include <string>

namespace smcsim::testing {

/// The `--db` value for the database file `path`. Normally `path` itself; when
/// SMCSIM_TEST_PG=<socketdir>:<port> is set (the Pg.* runs), the libpq URL
/// `postgresql:///t_<FNV-1a of the absolute path>?host=<socketdir>&port=<port>&user=postgres`,
/// the database created first if missing: the same path always names the same database, so a
/// restarted server keeps its data. A value with "://" is returned as is. ServerProcess applies
/// it to every `--db` argument and to SMCSIM_DB; call it when starting smcsim another way.
std::string test_db(const std::string& path);

/// "ok" when the database `path` (test_db's) is sound, else what is wrong: SQLite's PRAGMA
/// integrity_check on a file; on PostgreSQL, amcheck's bt_index_check of every B-tree index of
/// the schema (heap and index agree, the index is ordered).
std::string integrity_check(const std::string& path);

}  // namespace smcsim::testing
