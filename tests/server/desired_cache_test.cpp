#include "jobs/desired_cache.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <thread>
#include <vector>

#include "smcsim/errors.hpp"

namespace smcsim::server {
namespace {

Scenario with_trajectory(Trajectory trajectory) {
  Scenario s;
  s.trajectory = trajectory;
  return s;
}

TEST(DesiredCacheTest, TheSameKeyGivesTheSamePathWhateverTheControllerOrPlant) {
  DesiredCache cache;
  Scenario paper;
  const std::shared_ptr<const DesiredPath> first = cache.get(paper);
  ASSERT_NE(first, nullptr);
  EXPECT_TRUE(matches(*first, paper));
  Scenario point = paper;  // what a sweep varies
  point.controller = UnitVector{{10.0, 10.0}, 120.0, 0.0};
  point.payload = 1.0;
  point.simulation.record_every = 5;
  EXPECT_EQ(cache.get(point), first);
  EXPECT_EQ(cache.hits(), 1u);
  EXPECT_EQ(cache.size(), 1u);
  EXPECT_EQ(cache.bytes(), first->bytes());
  // And it is what the run computes itself.
  EXPECT_TRUE(simulate(point, {}, cache.get(point).get()).trace == simulate(point).trace);
}

TEST(DesiredCacheTest, AnotherTrajectoryRobotPeriodOrDurationIsAnotherPath) {
  DesiredCache cache;
  const Scenario paper;
  const auto first = cache.get(paper);
  std::vector<Scenario> others(5, paper);
  others[0].trajectory = Line{};
  others[1].trajectory = Circle{.period = 4.0};
  others[2].robot.l1 = 1.1;
  others[3].simulation.control_period = 2e-3;
  others[4].simulation.duration = 2.0;
  for (const Scenario& s : others) {
    const auto path = cache.get(s);
    EXPECT_NE(path, first);
    EXPECT_TRUE(matches(*path, s));
    EXPECT_FALSE(matches(*path, paper));
  }
  EXPECT_EQ(cache.hits(), 0u);
  EXPECT_EQ(cache.size(), 6u);
}

TEST(DesiredCacheTest, KeepsAtMostItsEntriesDroppingTheLeastRecentlyUsed) {
  DesiredCache cache(2);
  const Scenario a = with_trajectory(Circle{.period = 5.0});
  const Scenario b = with_trajectory(Circle{.period = 5.5});
  const Scenario c = with_trajectory(Circle{.period = 6.0});
  const auto path_a = cache.get(a);
  cache.get(b);
  EXPECT_EQ(cache.get(a), path_a);  // a is now the most recent
  cache.get(c);                     // drops b
  EXPECT_EQ(cache.size(), 2u);
  EXPECT_EQ(cache.get(a), path_a);
  const std::size_t hits = cache.hits();
  cache.get(b);  // computed again
  EXPECT_EQ(cache.hits(), hits);
  EXPECT_EQ(cache.size(), 2u);
}

TEST(DesiredCacheTest, KeepsAtMostItsBytesAndGivesNoPathLargerThanThat) {
  const std::size_t paper_bytes = 5001 * sizeof(DesiredPath::Sample);
  DesiredCache cache(8, paper_bytes + paper_bytes / 2);
  const Scenario a = with_trajectory(Circle{.period = 5.0});
  const Scenario b = with_trajectory(Circle{.period = 5.5});  // also 5,001 samples
  cache.get(a);
  cache.get(b);
  EXPECT_EQ(cache.size(), 1u);
  EXPECT_LE(cache.bytes(), paper_bytes + paper_bytes / 2);
  Scenario long_run = a;
  long_run.simulation.duration = 10.0;  // 10,001 samples: above the limit
  EXPECT_EQ(cache.get(long_run), nullptr);  // simulate() computes the states in the run
  EXPECT_EQ(cache.size(), 1u);
}

TEST(DesiredCacheTest, AnInvalidScenarioIsAnInputErrorAndNothingIsKept) {
  DesiredCache cache;
  const Scenario far = with_trajectory(Circle{{3.0, 3.0}, 0.5, 5.0, Elbow::kDown});
  EXPECT_THROW(cache.get(far), InputError);
  EXPECT_THROW(cache.get(far), InputError);
  EXPECT_EQ(cache.size(), 0u);
}

TEST(DesiredCacheTest, ConcurrentGetsShareOnePathPerKey) {
  DesiredCache cache(4);
  const std::vector<Scenario> keys = {with_trajectory(Circle{.period = 1.0}),
                                      with_trajectory(Line{.duration = 1.0}),
                                      with_trajectory(Circle{.period = 1.5})};
  constexpr int kThreads = 4;
  constexpr int kGets = 30;
  std::vector<std::vector<std::shared_ptr<const DesiredPath>>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kGets; ++i) {
        Scenario s = keys[static_cast<std::size_t>(i + t) % keys.size()];
        s.simulation.duration = motion_time(s.trajectory);
        got[static_cast<std::size_t>(t)].push_back(cache.get(s));
      }
    });
  }
  for (std::thread& t : threads) t.join();
  // Every get of one key gave the one pointer: computed once, however the threads raced.
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const DesiredPath* seen = nullptr;
    for (int t = 0; t < kThreads; ++t) {
      for (int i = 0; i < kGets; ++i) {
        if (static_cast<std::size_t>(i + t) % keys.size() != k) continue;
        const DesiredPath* p = got[static_cast<std::size_t>(t)][static_cast<std::size_t>(i)].get();
        if (seen == nullptr) seen = p;
        EXPECT_EQ(p, seen) << "key " << k;
      }
    }
  }
  EXPECT_EQ(cache.size(), keys.size());
  EXPECT_EQ(cache.hits(), static_cast<std::size_t>(kThreads * kGets) - keys.size());
}

}  // namespace
}  // namespace smcsim::server
