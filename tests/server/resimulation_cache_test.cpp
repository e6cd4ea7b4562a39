// The cache of traces simulated again: once per key however many ask at once, kept within its
// bytes, a bound on simulations at once, and failures not kept.
#include "api/resimulation_cache.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <future>
#include <stdexcept>
#include <thread>
#include <vector>

#include "api/problem.hpp"

namespace smcsim::server {
namespace {

// A trace of `samples` samples of 17 channels: 136 bytes a sample.
Trace trace_of(std::size_t samples, double value = 1.0) {
  Trace t(samples);
  Sample s{};
  s.fill(value);
  for (std::size_t k = 0; k < samples; ++k) t.push_back(s);
  return t;
}

// Polls `done` every millisecond until it holds or 30 s have passed; whether it holds.
template <class Done>
bool poll_until(Done done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!done() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

// A simulation held until open(): started() says it is under way, so that a test can ask the
// cache while it runs.
class Gate {
 public:
  // A simulate() for the cache that waits at the gate, then gives `result()` (or throws it).
  template <class Result>
  std::function<Trace()> simulation(Result result) {
    return [this, result] {
      started_ = true;
      opened_.wait();
      return result();
    };
  }
  bool started() { return poll_until([this] { return started_.load(); }); }
  void open() { release_.set_value(); }

 private:
  std::promise<void> release_;
  std::shared_future<void> opened_ = release_.get_future().share();
  std::atomic<bool> started_{false};
};

TEST(ResimulationCache, AKeyAskedForManyTimesAtOnceIsSimulatedOnce) {
  ResimulationCache cache(1 << 20, 2);
  std::atomic<int> runs{0};
  Gate gate;  // every other request arrives while the first simulates
  const std::function<Trace()> simulate = gate.simulation([&] {
    ++runs;
    return trace_of(10);
  });
  // One to simulate and as many waiters as the bound lets wait (more would be refused: 503).
  std::vector<std::future<std::shared_ptr<const Trace>>> answers;
  for (std::size_t i = 0; i < 1 + ResimulationCache::kMaxWaiting; ++i) {
    answers.push_back(std::async(std::launch::async, [&] { return cache.get("p", simulate); }));
  }
  // Until the first request is simulating, then let it finish.
  ASSERT_TRUE(gate.started());
  gate.open();
  const std::shared_ptr<const Trace> first = answers[0].get();
  for (std::size_t i = 1; i < answers.size(); ++i) {
    EXPECT_EQ(answers[i].get().get(), first.get()) << "one shared trace";
  }
  EXPECT_EQ(runs.load(), 1);
  EXPECT_EQ(cache.simulations(), 1u);
  // Asked again later: kept.
  EXPECT_EQ(cache.get("p", simulate).get(), first.get());
  EXPECT_EQ(runs.load(), 1);
}

TEST(ResimulationCache, TheLeastRecentlyUsedGoPastTheBudget) {
  // 100 samples of 17 doubles: 13,600 bytes each; room for two.
  ResimulationCache cache(30000, 2);
  int runs = 0;
  const auto simulate = [&] {
    ++runs;
    return trace_of(100);
  };
  cache.get("a", simulate);
  cache.get("b", simulate);
  cache.get("a", simulate);  // a is now the most recent
  cache.get("c", simulate);  // evicts b
  EXPECT_EQ(runs, 3);
  EXPECT_LE(cache.bytes(), 30000u);
  cache.get("a", simulate);
  EXPECT_EQ(runs, 3) << "a was kept";
  cache.get("b", simulate);
  EXPECT_EQ(runs, 4) << "b was evicted";
}

TEST(ResimulationCache, BeyondItsSimulationsAtOnceAnotherKeyIsRefusedWith503) {
  ResimulationCache cache(1 << 20, 1);
  Gate gate;
  auto busy = std::async(std::launch::async, [&] {
    return cache.get("slow", gate.simulation([] { return trace_of(5); }));
  });
  ASSERT_TRUE(gate.started());
  try {
    cache.get("other", [] { return trace_of(5); });
    ADD_FAILURE() << "a second simulation ran beside the first";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 503);
  }
  gate.open();
  EXPECT_EQ(busy.get()->size(), 5u);
  EXPECT_EQ(cache.get("other", [] { return trace_of(5); })->size(), 5u) << "free again";
}

TEST(ResimulationCache, AFailedSimulationIsNotKeptAndItsWaitersGetTheFailure) {
  ResimulationCache cache(1 << 20, 1);
  Gate gate;
  auto failing = std::async(std::launch::async, [&] {
    return cache.get("p", gate.simulation([]() -> Trace { throw std::runtime_error("diverged"); }));
  });
  ASSERT_TRUE(gate.started());
  auto waiter = std::async(std::launch::async, [&] { return cache.get("p", [] {
    return trace_of(1);  // not called: it waits for the first
  }); });
  poll_until([&] { return cache.waiting() > 0; });
  ASSERT_EQ(cache.waiting(), 1u);
  gate.open();
  EXPECT_THROW(failing.get(), std::runtime_error);
  EXPECT_THROW(waiter.get(), std::runtime_error);
  EXPECT_EQ(cache.bytes(), 0u);
  EXPECT_EQ(cache.waiting(), 0u);
  // Nothing kept, and the slot of the one simulation at once given back.
  EXPECT_EQ(cache.get("p", [] { return trace_of(3); })->size(), 3u);
}

TEST(ResimulationCache, WaitersBeyondTheirBoundAreRefusedWith503) {
  ResimulationCache cache(1 << 20, 1);
  Gate gate;
  auto busy = std::async(std::launch::async, [&] {
    return cache.get("p", gate.simulation([] { return trace_of(2); }));
  });
  ASSERT_TRUE(gate.started());
  std::vector<std::future<std::shared_ptr<const Trace>>> waiters;
  for (std::size_t i = 0; i < ResimulationCache::kMaxWaiting; ++i) {
    waiters.push_back(
        std::async(std::launch::async, [&] { return cache.get("p", [] { return trace_of(1); }); }));
  }
  poll_until([&] { return cache.waiting() >= ResimulationCache::kMaxWaiting; });
  ASSERT_EQ(cache.waiting(), ResimulationCache::kMaxWaiting);
  try {
    cache.get("p", [] { return trace_of(1); });
    ADD_FAILURE() << "one more waiter than the bound was let in";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status(), 503);
  }
  gate.open();
  for (auto& w : waiters) EXPECT_EQ(w.get()->size(), 2u);
  EXPECT_EQ(busy.get()->size(), 2u);
}

TEST(ResimulationCache, ATraceLargerThanTheWholeBudgetIsAnsweredButNotKept) {
  ResimulationCache cache(1000, 2);  // below one trace of 100 samples (13,600 bytes)
  int runs = 0;
  const auto simulate = [&] {
    ++runs;
    return trace_of(100);
  };
  EXPECT_EQ(cache.get("big", simulate)->size(), 100u);
  EXPECT_EQ(cache.bytes(), 0u);
  cache.get("big", simulate);
  EXPECT_EQ(runs, 2);
}

}  // namespace
}  // namespace smcsim::server
