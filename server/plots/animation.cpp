#include "plots/animation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <vector>

#include "plots/chart.hpp"

namespace smcsim::plots {
namespace {

using C = Channel;

// Pixel coordinates to 0.1 px: the file's size is mostly numbers.
std::string px(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.1f", v);
  return buffer;
}

// "%.4g" and a suffix: "2.5s" (an SMIL clock value), "2.5 s" (a label), "0.25x".
std::string short_number(double v, const char* suffix) {
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "%.4g%s", v, suffix);
  return buffer;
}

// Metres to pixels, the same scale on both axes, y up.
struct Scene {
  double x0, y0, scale, left, bottom;
  [[nodiscard]] double sx(double x) const { return left + (x - x0) * scale; }
  [[nodiscard]] double sy(double y) const { return bottom - (y - y0) * scale; }
  [[nodiscard]] std::string at(double x, double y) const { return px(sx(x)) + "," + px(sy(y)); }
};

// The sample at or just after simulated time t (samples sorted by t).
std::size_t sample_at(std::span<const double> t, double time) {
  const auto it = std::lower_bound(t.begin(), t.end(), time);
  return std::min(static_cast<std::size_t>(it - t.begin()), t.size() - 1);
}

// An <animate> element of the attribute over the values, one per frame; none for a still.
using Animate =
    std::function<std::string(const std::string&, const std::string&, const std::string&)>;

// A path revealed as the animation plays: a polyline over `indices` of (x, y), drawn whole as
// its base value (what a renderer without SMIL shows) and hidden by its dash offset until the
// frame that reaches each point.
std::string traced_path(const Scene& sc, std::span<const double> x, std::span<const double> y,
                        const std::vector<std::size_t>& indices,
                        const std::vector<std::size_t>& frames, const std::string& style,
                        const Animate& animate) {
  // The path length up to each index kept; a point less than half a pixel from the last kept
  // one is left out (a slow stretch would otherwise be the same pixel many times over).
  std::vector<std::size_t> kept;
  std::vector<double> length;
  std::string points;
  double last_x = 0.0, last_y = 0.0;
  for (std::size_t k = 0; k < indices.size(); ++k) {
    const double px_x = sc.sx(x[indices[k]]), px_y = sc.sy(y[indices[k]]);
    const double step = kept.empty() ? 0.0 : std::hypot(px_x - last_x, px_y - last_y);
    if (!kept.empty() && step < 0.5 && k + 1 < indices.size()) continue;
    length.push_back(kept.empty() ? 0.0 : length.back() + step);
    kept.push_back(indices[k]);
    points += (k > 0 ? " " : "") + px(px_x) + "," + px(px_y);
    last_x = px_x;
    last_y = px_y;
  }
  // Slightly longer than the path: round-off must not leave a dot of it visible at the start.
  const double total = length.empty() ? 0.0 : length.back() + 1.0;
  std::string offsets;
  std::size_t k = 0;
  for (const std::size_t f : frames) {
    while (k + 1 < kept.size() && kept[k] < f) ++k;
    offsets += (offsets.empty() ? "" : ";") + px(total - length[k]);
  }
  return "<polyline fill=\"none\" " + style + " stroke-dasharray=\"" + px(total) + " " + px(total) +
         "\" stroke-dashoffset=\"0\" points=\"" + points + "\">\n" +
         animate("stroke-dashoffset", offsets, "") + "</polyline>\n";
}

}  // namespace

std::size_t animation_frames(double duration, double speed) {
  if (!(duration > 0.0) || !(speed > 0.0)) return 1;
  const double wall = duration / speed;
  const double wanted = std::ceil(wall * kAnimationFps);
  return static_cast<std::size_t>(std::clamp(wanted, 1.0, static_cast<double>(kMaxAnimationFrames - 1))) + 1;
}

std::string render_animation(const Trace& trace, const PlotContext& ctx, int width, int height,
                             double speed, const std::string& id) {
  const double w = width, h = height;
  constexpr double kTitle = 34, kBar = 44, kMargin = 12;
  const auto t = trace[C::kT];
  const auto q1 = trace[C::kQ1], qd1 = trace[C::kQd1];
  const auto x = trace[C::kX], y = trace[C::kY], xd = trace[C::kXd], yd = trace[C::kYd];
  const double reach = ctx.l1 + ctx.l2;

  // The scene: the base, both arms and both paths, with a margin, never beyond the reach.
  double lo_x = 0.0, hi_x = 0.0, lo_y = 0.0, hi_y = 0.0;
  const auto include = [&](double mx, double my) {
    if (!std::isfinite(mx) || !std::isfinite(my)) return;
    lo_x = std::min(lo_x, mx);
    hi_x = std::max(hi_x, mx);
    lo_y = std::min(lo_y, my);
    hi_y = std::max(hi_y, my);
  };
  for (std::size_t i = 0; i < trace.size(); ++i) {
    include(x[i], y[i]);
    include(xd[i], yd[i]);
    include(ctx.l1 * std::cos(q1[i]), ctx.l1 * std::sin(q1[i]));
    include(ctx.l1 * std::cos(qd1[i]), ctx.l1 * std::sin(qd1[i]));
  }
  if (trace.empty()) {
    lo_x = lo_y = -reach;
    hi_x = hi_y = reach;
  }
  const double pad = 0.08 * std::max({hi_x - lo_x, hi_y - lo_y, 0.1});
  lo_x = std::max(lo_x - pad, -reach * 1.05);
  hi_x = std::min(hi_x + pad, reach * 1.05);
  lo_y = std::max(lo_y - pad, -reach * 1.05);
  hi_y = std::min(hi_y + pad, reach * 1.05);
  const double area_w = w - 2 * kMargin, area_h = h - kTitle - kBar - kMargin;
  const double scale = std::min(area_w / (hi_x - lo_x), area_h / (hi_y - lo_y));
  const double left = kMargin + (area_w - scale * (hi_x - lo_x)) / 2;
  const double bottom = kTitle + area_h - (area_h - scale * (hi_y - lo_y)) / 2;
  const Scene sc{lo_x, lo_y, scale, left, bottom};

  const double duration = trace.empty() ? 0.0 : t.back() - t.front();
  const std::size_t n_frames = trace.size() < 2 ? 1 : animation_frames(duration, speed);
  std::vector<std::size_t> frames;
  for (std::size_t k = 0; k < n_frames && !trace.empty(); ++k) {
    const double tk = n_frames == 1 ? t.back()
                                    : t.front() + duration * static_cast<double>(k) /
                                                      static_cast<double>(n_frames - 1);
    frames.push_back(sample_at(t, tk));
  }

  std::string body;
  body +=
      "<text x=\"" + px(w / 2) +
      "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\" font-weight=\"bold\" fill=\"#111\">" +
      xml_escape(ctx.title) + "</text>\n";
  body += "<defs><clipPath id=\"" + id + "scene\"><rect x=\"" + px(kMargin) + "\" y=\"" +
          px(kTitle) + "\" width=\"" + px(area_w) + "\" height=\"" + px(area_h) +
          "\"/></clipPath></defs>\n";
  body += "<g clip-path=\"url(#" + id + "scene)\">\n";
  // The workspace boundary (and the inner one of unequal links).
  for (const double r : {reach, std::abs(ctx.l1 - ctx.l2)}) {
    if (r <= 0.0) continue;
    body += "<circle cx=\"" + px(sc.sx(0)) + "\" cy=\"" + px(sc.sy(0)) + "\" r=\"" + px(r * scale) +
            "\" fill=\"none\" stroke=\"#bbbbbb\" stroke-dasharray=\"4 4\"/>\n";
  }

  if (frames.empty()) return svg_document(w, h, ctx.title + ": animation", body + "</g>\n");

  // Every animation starts together, freezes on its last frame, and starts again a second
  // after the first one ends: the loop holds the finished picture for a moment. One frame (a
  // run of one sample) is a still picture.
  const bool moving = frames.size() >= 2;
  char dur[48];  // a clock value: no exponent
  std::snprintf(dur, sizeof dur, "%.3fs", duration / speed);
  const std::string timing = "dur=\"" + std::string(dur) + "\" begin=\"0s;" + id +
                             "clock.end+1s\" fill=\"freeze\" calcMode=\"linear\"";
  const auto animate = [&](const std::string& attribute, const std::string& values,
                           const std::string& extra = "") {
    return moving ? "<animate " + extra + "attributeName=\"" + attribute + "\" " + timing +
                        " values=\"" + values + "\"/>\n"
                  : std::string();
  };

  // The paths through every frame's sample and at most about kMaxPathPoints in all.
  const std::size_t stride = std::max<std::size_t>(1, trace.size() / kMaxPathPoints);
  std::vector<std::size_t> indices = frames;
  for (std::size_t i = 0; i < trace.size(); i += stride) indices.push_back(i);
  indices.push_back(trace.size() - 1);
  std::sort(indices.begin(), indices.end());
  indices.erase(std::unique(indices.begin(), indices.end()), indices.end());
  body += traced_path(sc, xd, yd, indices, frames,
                      "stroke=\"#bbbbbb\" stroke-width=\"4\" stroke-linecap=\"round\"", animate);
  body += traced_path(sc, x, y, indices, frames,
                      "stroke=\"" + std::string(kPalette[0]) + "\" stroke-width=\"1.5\"", animate);

  // The arms: base, elbow, tip per frame.
  const auto arm = [&](std::span<const double> a1, std::span<const double> tx,
                       std::span<const double> ty, std::size_t i) {
    return sc.at(0, 0) + " " + sc.at(ctx.l1 * std::cos(a1[i]), ctx.l1 * std::sin(a1[i])) + " " +
           sc.at(tx[i], ty[i]);
  };
  const auto animated_arm = [&](std::span<const double> a1, std::span<const double> tx,
                                std::span<const double> ty, const std::string& style,
                                const std::string& extra) {
    std::string values;
    for (const std::size_t f : frames) values += (values.empty() ? "" : ";") + arm(a1, tx, ty, f);
    return "<polyline fill=\"none\" stroke-linejoin=\"round\" stroke-linecap=\"round\" " + style +
           " points=\"" + arm(a1, tx, ty, frames.back()) + "\">\n" +
           animate("points", values, extra) + "</polyline>\n";
  };
  body += animated_arm(qd1, xd, yd,
                       "stroke=\"#999999\" stroke-width=\"3\" stroke-dasharray=\"6 4\"", "");
  body += animated_arm(q1, x, y, "stroke=\"#222222\" stroke-width=\"5\" opacity=\"0.85\"",
                       "id=\"" + id + "clock\" ");
  // The tip's marker on the actual path.
  std::string tip_x, tip_y;
  for (const std::size_t f : frames) {
    tip_x += (tip_x.empty() ? "" : ";") + px(sc.sx(x[f]));
    tip_y += (tip_y.empty() ? "" : ";") + px(sc.sy(y[f]));
  }
  body += "<circle r=\"4.5\" fill=\"" + std::string(kPalette[1]) + "\" cx=\"" +
          px(sc.sx(x[frames.back()])) + "\" cy=\"" + px(sc.sy(y[frames.back()])) + "\">\n" +
          animate("cx", tip_x) + animate("cy", tip_y) + "</circle>\n";
  body += "</g>\n";
  body += "<circle cx=\"" + px(sc.sx(0)) + "\" cy=\"" + px(sc.sy(0)) +
          "\" r=\"5\" fill=\"#222222\"/>\n";

  // The clock: a bar filling over the run, its ends labelled with the simulated times.
  const double bar_y = h - kBar + 10, bar_w = w - 2 * kMargin - 120;
  const std::string bar = "<rect x=\"" + px(kMargin + 60) + "\" y=\"" + px(bar_y) + "\" width=\"" +
                          px(bar_w) + "\" height=\"8\" ";
  body += bar + "fill=\"#eeeeee\" stroke=\"#cccccc\"/>\n";
  body += bar + "fill=\"" + std::string(kPalette[0]) + "\">\n" +
          animate("width", "0;" + px(bar_w)) + "</rect>\n";
  const std::string label = "font-size=\"11\" fill=\"#333\" y=\"" + px(bar_y + 8) + "\"";
  body += "<text " + label + " x=\"" + px(kMargin + 54) +
          "\" text-anchor=\"end\">t = " + short_number(t.front(), " s") + "</text>\n";
  body += "<text " + label + " x=\"" + px(kMargin + 66 + bar_w) + "\">" +
          short_number(t.back(), " s") + "</text>\n";
  const std::string pace =
      speed == 1.0 ? std::string("real time") : "speed " + short_number(speed, "x") + " real time";
  body += "<text x=\"" + px(w / 2) + "\" y=\"" + px(bar_y + 28) +
          "\" text-anchor=\"middle\" font-size=\"11\" fill=\"#555\">" + pace + ", " +
          std::to_string(frames.size()) +
          " frames · desired path and arm grey, actual path blue, arm black</text>\n";
  return svg_document(w, h, ctx.title + ": animation", body);
}

}  // namespace smcsim::plots
