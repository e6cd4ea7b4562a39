#include "http/lifo_pool.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <future>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

namespace smcsim::server {
namespace {

// Polls with a deadline far beyond what a right answer needs (no test here waits that long).
bool eventually(const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::yield();
  }
  return true;
}

TEST(LifoPool, TasksOneAfterAnotherRunOnOneThread) {
  LifoPool pool(8, 8);
  std::atomic<int> ran{0};
  for (int i = 0; i < 20; ++i) {
    pool.enqueue([&] { ++ran; });
    ASSERT_TRUE(eventually([&] { return ran == i + 1 && pool.idle_threads() == 1; }));
  }
  EXPECT_EQ(pool.threads(), 1u) << "a thread is started only when every started one is busy";
}

TEST(LifoPool, TheThreadThatWentIdleLastTakesTheNextTask) {
  LifoPool pool(8, 8);
  std::vector<std::promise<void>> release(3);
  std::vector<std::thread::id> ids(3);
  for (int i = 0; i < 3; ++i) {
    pool.enqueue([&, i, go = release[static_cast<std::size_t>(i)].get_future().share()] {
      ids[static_cast<std::size_t>(i)] = std::this_thread::get_id();
      go.wait();
    });
  }
  ASSERT_TRUE(eventually([&] { return pool.threads() == 3; }));
  // Released in the order 0, 2, 1: thread 1 goes idle last.
  for (const std::size_t i : {0u, 2u, 1u}) {
    const std::size_t before = pool.idle_threads();  // read before the release, not after
    release[i].set_value();
    ASSERT_TRUE(eventually([&] { return pool.idle_threads() == before + 1; }));
  }
  std::promise<std::thread::id> next;
  pool.enqueue([&] { next.set_value(std::this_thread::get_id()); });
  EXPECT_EQ(next.get_future().get(), ids[1]);
  EXPECT_EQ(pool.threads(), 3u);
}

TEST(LifoPool, PastMaxActiveTasksQueueAndRunInTheirOrder) {
  LifoPool pool(1, 4);
  std::promise<void> release;
  pool.enqueue([go = release.get_future().share()] { go.wait(); });
  std::mutex m;
  std::vector<int> order;
  for (int i = 0; i < 5; ++i) {
    pool.enqueue([&, i] {
      std::lock_guard lock(m);
      order.push_back(i);
    });
  }
  EXPECT_EQ(pool.threads(), 1u) << "no thread is started past max_active";
  release.set_value();
  ASSERT_TRUE(eventually([&] {
    std::lock_guard lock(m);
    return order.size() == 5;
  }));
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(pool.threads(), 1u);
}

TEST(LifoPool, AWaitingTaskLetsAQueuedOneRunOnAnotherThread) {
  LifoPool pool(1, 3);
  std::promise<void> release_a;
  std::promise<void> release_b;
  std::atomic<bool> a_done{false};
  std::atomic<bool> b_ran{false};
  std::atomic<bool> c_ran{false};
  pool.enqueue([&, go = release_a.get_future().share()] {
    {
      const LifoPool::Waiting waiting;
      go.wait();
    }
    a_done = true;
  });
  pool.enqueue([&, go = release_b.get_future().share()] {
    b_ran = true;
    go.wait();  // busy, not waiting: counts against max_active
  });
  ASSERT_TRUE(eventually([&] { return b_ran.load(); })) << "B runs while A waits";
  pool.enqueue([&] { c_ran = true; });
  EXPECT_EQ(pool.active(), 1u);
  EXPECT_EQ(pool.threads(), 2u) << "C is queued behind B, on no new thread";
  release_a.set_value();  // A counts again (2 active, above the bound) and finishes
  ASSERT_TRUE(eventually([&] { return a_done && pool.active() <= 1; }));
  // A's thread, now idle, may take C only once B is done: active is still 1 (B).
  EXPECT_FALSE(c_ran);
  release_b.set_value();
  ASSERT_TRUE(eventually([&] { return c_ran.load(); }));
  EXPECT_EQ(pool.threads(), 2u);
}

TEST(LifoPool, WaitingTasksTakeThreadsUpToMaxThreads) {
  LifoPool pool(1, 2);
  std::promise<void> release;
  std::shared_future<void> go = release.get_future().share();
  std::atomic<int> waiting{0};
  std::atomic<bool> c_ran{false};
  for (int i = 0; i < 2; ++i) {
    pool.enqueue([&, go] {
      const LifoPool::Waiting scope;
      ++waiting;
      go.wait();
    });
  }
  ASSERT_TRUE(eventually([&] { return waiting == 2; }));
  pool.enqueue([&] { c_ran = true; });
  // Both threads are blocked in their waits: C has no thread to run on.
  EXPECT_EQ(pool.threads(), 2u);
  EXPECT_EQ(pool.active(), 0u);
  EXPECT_FALSE(c_ran);
  release.set_value();
  ASSERT_TRUE(eventually([&] { return c_ran.load(); }));
  EXPECT_EQ(pool.threads(), 2u);
}

TEST(LifoPool, AnIdleTaskMakesRoomUntilItResumes) {
  LifoPool pool(1, 2);
  std::promise<void> wake_a;
  std::promise<void> release_a;
  std::atomic<int> stage{0};
  std::atomic<bool> b_ran{false};
  pool.enqueue([&, wake = wake_a.get_future().share(), go = release_a.get_future().share()] {
    LifoPool::idle();  // a kept-alive connection between two requests
    LifoPool::idle();  // twice: no-op
    stage = 1;
    wake.wait();
    LifoPool::resumed();
    LifoPool::resumed();
    stage = 2;
    go.wait();
  });
  ASSERT_TRUE(eventually([&] { return stage == 1; }));
  EXPECT_EQ(pool.active(), 0u);
  pool.enqueue([&] { b_ran = true; });
  ASSERT_TRUE(eventually([&] { return b_ran && pool.idle_threads() == 1; }))
      << "B runs while A is idle";
  wake_a.set_value();
  ASSERT_TRUE(eventually([&] { return stage == 2; }));
  EXPECT_EQ(pool.active(), 1u) << "A counts again, once";
  {
    // Waiting inside a resumed task takes it out and puts it back.
    std::atomic<bool> c_ran{false};
    pool.enqueue([&] { c_ran = true; });  // queued: A is active
    EXPECT_FALSE(c_ran);
    release_a.set_value();  // A ends: C runs
    ASSERT_TRUE(eventually([&] { return c_ran.load() && pool.active() == 0; }));
  }
  EXPECT_EQ(pool.threads(), 2u);
}

TEST(LifoPool, WaitingOffAPoolThreadChangesNothing) {
  LifoPool pool(1, 1);
  { const LifoPool::Waiting waiting; }
  LifoPool::idle();
  LifoPool::resumed();
  EXPECT_EQ(pool.active(), 0u);
  EXPECT_EQ(pool.threads(), 0u);
}

TEST(LifoPool, ShutdownRunsTheTasksStillWaitingAndJoins) {
  std::atomic<int> ran{0};
  {
    LifoPool pool(2, 2);
    std::promise<void> release;
    std::shared_future<void> go = release.get_future().share();
    for (int i = 0; i < 2; ++i)
      pool.enqueue([&ran, go] {
        go.wait();
        ++ran;
      });
    for (int i = 0; i < 6; ++i) pool.enqueue([&ran] { ++ran; });
    release.set_value();
    pool.shutdown();
    EXPECT_EQ(ran, 8);
    pool.shutdown();  // idempotent, and the destructor's a third time
  }
  EXPECT_EQ(ran, 8);
}

TEST(LifoPool, AThrowingTaskLeavesItsThreadServing) {
  LifoPool pool(1, 1);
  std::atomic<int> ran{0};
  pool.enqueue([] { throw std::runtime_error("from a test"); });
  pool.enqueue([&] { ++ran; });
  ASSERT_TRUE(eventually([&] { return ran == 1; }));
  EXPECT_EQ(pool.threads(), 1u);
}

TEST(LifoPool, ManyProducersAtOnceRunEveryTaskOnAtMostTheBound) {
  LifoPool pool(4, 16);
  std::atomic<int> ran{0};
  std::vector<std::thread> producers;
  for (int p = 0; p < 8; ++p) {
    producers.emplace_back([&] {
      for (int i = 0; i < 500; ++i) pool.enqueue([&] { ++ran; });
    });
  }
  for (std::thread& t : producers) t.join();
  pool.shutdown();
  EXPECT_EQ(ran, 4000);
  EXPECT_LE(pool.threads(), 4u);
}

}  // namespace
}  // namespace smcsim::server
