#pragma once
// The arm in motion (GET /v1/jobs/{id}/plots/animation.svg): a self-contained SVG animated with
// SMIL, no script.

#include <cstddef>
#include <string>

#include "plots/plots.hpp"
#include "smcsim/trace.hpp"

namespace smcsim::plots {

/// ?speed= bounds: simulated seconds per second of animation (1 = real time).
inline constexpr double kMinSpeed = 0.01;
inline constexpr double kMaxSpeed = 100.0;
/// Default size, px (a square scene under a title line and over a time bar).
inline constexpr int kAnimationWidth = 640;
inline constexpr int kAnimationHeight = 640;
/// Frames per second of animation at most, and frames at most: a long run played in real time
/// gets fewer frames per second rather than a larger file (the paper's 5 s run: 151 frames).
inline constexpr double kAnimationFps = 30.0;
inline constexpr std::size_t kMaxAnimationFrames = 1800;
/// Points of each traced path at most (the frames' own samples are among them).
inline constexpr std::size_t kMaxPathPoints = 2000;

/// Both links of the actual arm (q1, q2 of the trace) and of the desired one (qd1, qd2) with
/// the tip tracing the actual path (x, y) and the desired one (xd, yd), over the workspace
/// boundary. Played in `duration / speed` seconds of wall time, then held for one second and
/// repeated; a renderer without SMIL shows the last frame with both paths whole. Frames are
/// evenly spaced in simulated time, at most kAnimationFps per second of animation and
/// kMaxAnimationFrames in all. `speed` within [kMinSpeed, kMaxSpeed]; an empty trace gives a
/// still picture of the boundary. The document's ids start with `id_prefix`, so that several
/// can be inlined into one HTML page.
std::string render_animation(const Trace& trace, const PlotContext& context, int width, int height,
                             double speed = 1.0, const std::string& id_prefix = "anim-");

/// The number of frames render_animation draws for a run of `duration` s at `speed` (at least
/// 2 for a run with 2 samples or more).
std::size_t animation_frames(double duration, double speed);

}  // namespace smcsim::plots
