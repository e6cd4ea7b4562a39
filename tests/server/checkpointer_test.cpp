#include "store/checkpointer.hpp"

#include <gtest/gtest.h>

#include "temp_dir.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>
#include <string>
#include <vector>

namespace smcsim::server {
namespace {

class WalCheckpointerTest : public ::testing::Test {
 protected:
  std::string db() const { return dir_.file("wal.db"); }
  std::uintmax_t size_of(const std::string& suffix) const {
    std::error_code ec;
    const auto n = std::filesystem::file_size(db() + suffix, ec);
    return ec ? 0 : n;
  }

  // One transaction holding a blob of `bytes`.
  static void write_blob(Database& writer, std::size_t bytes) {
    const std::vector<char> blob(bytes, 'x');
    Statement put(writer, "INSERT INTO blobs (data) VALUES (?)");
    put.bind_blob(1, blob.data(), blob.size());
    put.step();
  }

  // Polls `done` until it holds or 30 s pass; no sleeps that a slow machine could outrun.
  template <class Done>
  static bool eventually(Done done) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!done()) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::yield();
    }
    return true;
  }

  testing::TempDir dir_;
};

TEST_F(WalCheckpointerTest, CheckpointsOnItsOwnThreadOnceTheWalHoldsAThousandPages) {
  Database writer(db());
  writer.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
  WalCheckpointer checkpointer(db(), writer);
  write_blob(writer, 1 << 20);  // ~257 pages: below the wake threshold
  EXPECT_EQ(checkpointer.checkpoints(), 0);
  for (int i = 0; i < 4; ++i) write_blob(writer, 1 << 20);  // past 1,000 pages
  ASSERT_TRUE(eventually([&] { return checkpointer.checkpoints() >= 1; }));
  // The commits woken for (the first four blobs at least) reached the database file itself.
  EXPECT_GE(size_of(""), 4u << 20);
}

TEST_F(WalCheckpointerTest, TheWalStaysBoundedUnderConstantWritesAndNothingIsLost) {
  constexpr int kBlobs = 100;  // 100 MiB through a WAL limited to 64 MiB
  {
    Database writer(db());
    writer.exec("CREATE TABLE blobs (id INTEGER PRIMARY KEY, data BLOB)");
    WalCheckpointer checkpointer(db(), writer);
    // kRestartPages pages plus one transaction (a 1 MiB blob and its b-tree pages), after
    // every write: the bound does not wait for the thread.
    const std::uintmax_t limit =
        std::uintmax_t{WalCheckpointer::kRestartPages} * 4096 + (2u << 20);
    std::uintmax_t largest = 0;
    for (int i = 0; i < kBlobs; ++i) {
      write_blob(writer, 1 << 20);
      largest = std::max(largest, size_of("-wal"));
    }
    EXPECT_LE(largest, limit);
  }
  Database reader(db());
  Statement count(reader, "SELECT count(*) FROM blobs WHERE length(data) = 1048576");
  ASSERT_TRUE(count.step());
  EXPECT_EQ(count.column_int(0), kBlobs);
}

}  // namespace
}  // namespace smcsim::server
