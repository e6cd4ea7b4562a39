#include "store/backup.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "store/sqlite.hpp"
#include "temp_dir.hpp"

namespace smcsim::server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class BackupTest : public ::testing::Test {
 protected:
  std::string source() const { return dir_.file("live.db"); }
  std::string copy() const { return dir_.file("copy.db"); }

  // `rows` rows of 4 kB each, in one transaction.
  static void add_rows(Database& db, int rows) {
    Transaction tx(db);
    Statement put(db, "INSERT INTO blobs (data) VALUES (?)");
    const std::string blob(4000, 'x');
    for (int i = 0; i < rows; ++i) {
      put.bind_blob(1, blob.data(), blob.size());
      put.step();
      put.reset();
    }
    tx.commit();
  }

  static std::int64_t rows_in(const std::string& path) {
    Database db(path);
    Statement count(db, "SELECT count(*) FROM blobs");
    count.step();
    return count.column_int(0);
  }

  static std::string integrity_of(const std::string& path) {
    Database db(path);
    Statement check(db, "PRAGMA integrity_check");
    check.step();
    return check.column_text(0);
  }

  std::set<std::string> files() const {
    std::set<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_.path())) {
      names.insert(entry.path().filename().string());
    }
    return names;
  }

  // The backup's message, or "" when it did not throw BackupError.
  static std::string failure_of(const std::string& from, const std::string& to,
                                const BackupOptions& options = {}) {
    try {
      backup_database(from, to, options);
    } catch (const BackupError& e) {
      return e.what();
    }
    return "";
  }

  static void write_text(const std::string& path, const std::string& text) {
    std::ofstream(path) << text;
  }
  static std::string read_text(const std::string& path) {
    std::ifstream in(path);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  testing::TempDir dir_;
};

TEST_F(BackupTest, CopiesEveryRowInStepsAndReportsPagesBytesAndTime) {
  {
    Database db(source());
    db.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
    add_rows(db, 200);  // about 200 pages
  }
  BackupOptions options;
  options.pages_per_step = 32;
  const BackupReport report = backup_database(source(), copy(), options);
  EXPECT_EQ(rows_in(copy()), 200);
  EXPECT_EQ(integrity_of(copy()), "ok");
  EXPECT_GE(report.pages, 200);
  EXPECT_GT(report.steps, 5);
  EXPECT_EQ(report.restarts, 0);
  EXPECT_EQ(report.bytes, report.pages * 4096);
  EXPECT_EQ(report.bytes, static_cast<std::int64_t>(fs::file_size(copy())));
  EXPECT_GT(report.seconds, 0.0);
  // Only the source and the copy: no temporary file, journal or -wal left behind.
  EXPECT_EQ(files(), (std::set<std::string>{"live.db", "copy.db"}));
}

TEST_F(BackupTest, CommitsStillInTheSourcesWalAreInTheCopy) {
  Database db(source());
  db.exec("PRAGMA wal_autocheckpoint=0");  // everything stays in live.db-wal
  db.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
  add_rows(db, 50);
  ASSERT_GT(fs::file_size(source() + "-wal"), 50u * 4000u);
  backup_database(source(), copy());
  EXPECT_EQ(rows_in(copy()), 50);
  EXPECT_FALSE(fs::exists(copy() + "-wal"));
}

TEST_F(BackupTest, WritesBetweenStepsRestartItUntilItCopiesTheRestInOneSnapshot) {
  Database writer(source());
  writer.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
  add_rows(writer, 100);
  BackupOptions options;
  options.pages_per_step = 16;
  options.max_restarts = 2;
  int writes = 0;
  // Another connection commits between every two steps, as the server does under load.
  options.on_step = [&](int, int) {
    add_rows(writer, 1);
    ++writes;
  };
  const BackupReport report = backup_database(source(), copy(), options);
  // Step 1 copies 16 pages; steps 2 and 3 start over (restarts 1 and 2); step 4 copies the
  // whole database as it is after the third write.
  EXPECT_EQ(report.restarts, 2);
  EXPECT_EQ(report.steps, 4);
  EXPECT_EQ(writes, 3);
  EXPECT_EQ(rows_in(copy()), 103);
  EXPECT_EQ(integrity_of(copy()), "ok");
}

TEST_F(BackupTest, RefusesAnExistingDestinationUnlessForced) {
  {
    Database db(source());
    db.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
    add_rows(db, 3);
  }
  write_text(copy(), "yesterday's backup");
  const std::string refused = failure_of(source(), copy());
  EXPECT_THAT(refused, HasSubstr(copy() + " exists"));
  EXPECT_THAT(refused, HasSubstr("--force"));
  EXPECT_EQ(read_text(copy()), "yesterday's backup");

  BackupOptions force;
  force.force = true;
  backup_database(source(), copy(), force);
  EXPECT_EQ(rows_in(copy()), 3);
}

TEST_F(BackupTest, AMissingSourceFailsAndCreatesNothing) {
  const std::string missing = dir_.file("missing.db");
  const std::string message = failure_of(missing, copy());
  EXPECT_THAT(message, HasSubstr(missing));
  EXPECT_THAT(message, HasSubstr("does not exist"));
  EXPECT_TRUE(files().empty());
}

TEST_F(BackupTest, AFileThatIsNotADatabaseFailsBeforeAnythingIsWritten) {
  write_text(source(), std::string(8192, 'n'));
  const std::string message = failure_of(source(), copy());
  EXPECT_THAT(message, HasSubstr(source()));
  EXPECT_THAT(message, HasSubstr("not a database"));
  EXPECT_EQ(files(), std::set<std::string>{"live.db"});
}

TEST_F(BackupTest, RefusesTheSourceItselfADirectoryAnOpenDestinationAndAMissingDirectory) {
  {
    Database db(source());
    db.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
  }
  BackupOptions force;
  force.force = true;
  EXPECT_THAT(failure_of(source(), source(), force), HasSubstr("the source database itself"));
  EXPECT_THAT(failure_of(source(), dir_.path(), force), HasSubstr("is a directory"));
  EXPECT_THAT(failure_of(source(), dir_.file("no/such/dir/copy.db")),
              HasSubstr("directory of destination"));
  // A -wal beside the destination would be replayed into the fresh copy when it is opened.
  write_text(copy() + "-wal", "");
  EXPECT_THAT(failure_of(source(), copy(), force), HasSubstr("looks open by SQLite"));
  EXPECT_EQ(files(), (std::set<std::string>{"live.db", "copy.db-wal"}));
}

TEST_F(BackupTest, ACopyThatFailsIntegrityCheckIsNotRenamedIntoPlace) {
  std::int64_t index_page = 0;
  {
    Database db(source());
    db.exec("CREATE TABLE keys (k TEXT)");
    db.exec("CREATE INDEX keys_by_k ON keys (k)");
    db.exec("WITH RECURSIVE n(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM n WHERE i < 100) "
            "INSERT INTO keys SELECT 'key-' || i FROM n");
    Statement root(db, "SELECT rootpage FROM sqlite_schema WHERE name = 'keys_by_k'");
    ASSERT_TRUE(root.step());
    index_page = root.column_int(0);
  }
  // Damage the index's cells (at the end of its page), not the table: the pages copy as they
  // are (the backup API does not read them), and only the check on the copy finds it.
  {
    std::fstream file(source(), std::ios::in | std::ios::out | std::ios::binary);
    file.seekp(index_page * 4096 - 200);
    const std::string garbage(200, '\x5a');
    file.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  const std::string message = failure_of(source(), copy());
  EXPECT_THAT(message, HasSubstr("fails PRAGMA integrity_check"));
  EXPECT_EQ(files(), std::set<std::string>{"live.db"});
}

TEST_F(BackupTest, TheCopyHasTheSourcesPermissions) {
  {
    Database db(source());
    db.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
  }
  ASSERT_EQ(::chmod(source().c_str(), 0640), 0);
  backup_database(source(), copy());
  struct stat st {};
  ASSERT_EQ(::stat(copy().c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
}

}  // namespace
}  // namespace smcsim::server
