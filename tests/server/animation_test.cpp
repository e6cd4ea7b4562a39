// The arm's animation: self-contained SMIL SVG, frames evenly spaced in simulated time, small.
#include "plots/animation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "smcsim/simulator.hpp"
#include "svg_check.hpp"

namespace smcsim::plots {
namespace {

using smcsim::testing::expect_valid_svg;

PlotContext context_of(const Scenario& s) {
  PlotContext ctx;
  ctx.title = "paper <job> & co";
  ctx.l1 = s.robot.l1;
  ctx.l2 = s.robot.l2;
  return ctx;
}

// The paper's scenario (the defaults): 5 s at Ts = 1 ms, 5001 samples. Simulated once.
const Trace& paper_trace() {
  static const Trace trace = [] {
    Result r = simulate(Scenario{});
    EXPECT_EQ(r.outcome, Outcome::kSucceeded);
    return std::move(r.trace);
  }();
  return trace;
}

std::size_t count(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (auto at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

// The values="..." of every <animate>, each split into its frames (no std::regex: its
// recursion overflows the stack on a list of 1500 frames).
std::vector<std::size_t> frames_per_animation(const std::string& svg) {
  std::vector<std::size_t> out;
  for (auto at = svg.find("<animate "); at != std::string::npos;
       at = svg.find("<animate ", at + 1)) {
    const auto values = svg.find("values=\"", at) + 8;
    out.push_back(count(svg.substr(values, svg.find('"', values) - values), ";") + 1);
  }
  return out;
}

// The value of every id="..." attribute.
std::vector<std::string> ids(const std::string& svg) {
  std::vector<std::string> out;
  for (auto at = svg.find(" id=\""); at != std::string::npos; at = svg.find(" id=\"", at + 1)) {
    out.push_back(svg.substr(at + 5, svg.find('"', at + 5) - at - 5));
  }
  return out;
}

TEST(Animation, PaperRunIsSelfContainedSmilUnder500kBInRealTime) {
  const Scenario s;
  const std::string svg =
      render_animation(paper_trace(), context_of(s), kAnimationWidth, kAnimationHeight);
  // The bound for the paper job; today about 45 kB, far below it.
  EXPECT_LT(svg.size(), 500'000u);
  EXPECT_EQ(svg.find("<script"), std::string::npos);
  EXPECT_EQ(svg.find("href"), std::string::npos) << "nothing fetched from elsewhere";
  EXPECT_NE(svg.find("dur=\"5.000s\""), std::string::npos) << "real time: 5 s of run, 5 s";
  EXPECT_NE(svg.find("&lt;job&gt; &amp; co"), std::string::npos) << "the title, escaped";
  // 30 frames per second of 5 s, and the first: every animated attribute has one per frame
  // except the time bar's width (linear from 0 to full).
  ASSERT_EQ(animation_frames(5.0, 1.0), 151u);
  const std::vector<std::size_t> frames = frames_per_animation(svg);
  // Two traced paths, two arms, the tip's cx and cy, the bar.
  ASSERT_EQ(frames.size(), 7u);
  EXPECT_EQ(std::count(frames.begin(), frames.end(), 151u), 6);
  EXPECT_EQ(std::count(frames.begin(), frames.end(), 2u), 1);
  expect_valid_svg(svg, "paper animation");
}

TEST(Animation, SpeedScalesTheDurationAndTheFrames) {
  const Scenario s;
  const std::string fast = render_animation(paper_trace(), context_of(s), 400, 400, 2.0);
  EXPECT_NE(fast.find("dur=\"2.500s\""), std::string::npos);
  EXPECT_EQ(frames_per_animation(fast).front(), 76u);  // 30 per second of 2.5 s, and the first
  const std::string slow = render_animation(paper_trace(), context_of(s), 400, 400, 0.1);
  EXPECT_NE(slow.find("dur=\"50.000s\""), std::string::npos);
  // 50 s at 30 frames per second: 1501 frames, below kMaxAnimationFrames.
  EXPECT_EQ(frames_per_animation(slow).front(), 1501u);
  EXPECT_NE(slow.find("speed 0.1x"), std::string::npos);
}

TEST(Animation, LongRunsAreCappedInFramesNotInDuration) {
  EXPECT_EQ(animation_frames(2000.0, 1.0), kMaxAnimationFrames);
  EXPECT_EQ(animation_frames(2000.0, 100.0), 601u);  // 20 s at 30 frames per second, and the first
  EXPECT_GE(animation_frames(1e-6, 1.0), 2u);
}

TEST(Animation, IdsCarryThePrefixSoThatSeveralFitInOnePage) {
  const Scenario s;
  const std::string svg = render_animation(paper_trace(), context_of(s), 400, 400, 1.0, "r1-");
  EXPECT_NE(svg.find("id=\"r1-clock\""), std::string::npos);
  EXPECT_NE(svg.find("begin=\"0s;r1-clock.end+1s\""), std::string::npos);
  EXPECT_NE(svg.find("url(#r1-scene)"), std::string::npos);
  const std::vector<std::string> all = ids(svg);
  EXPECT_EQ(all.size(), 2u);
  for (const std::string& id : all) EXPECT_TRUE(id.starts_with("r1-")) << id;
}

TEST(Animation, EmptyAndOneSampleTracesAreStillPictures) {
  const Scenario s;
  const std::string empty = render_animation(Trace{}, context_of(s), 300, 300);
  EXPECT_EQ(empty.find("<animate"), std::string::npos);
  expect_valid_svg(empty, "empty");
  Trace one;
  one.push_back(paper_trace().sample(0));
  const std::string still = render_animation(one, context_of(s), 300, 300);
  EXPECT_EQ(still.find("<animate"), std::string::npos);
  EXPECT_NE(still.find("<polyline"), std::string::npos) << "the arm, where it stands";
  expect_valid_svg(still, "one sample");
}

}  // namespace
}  // namespace smcsim::plots
