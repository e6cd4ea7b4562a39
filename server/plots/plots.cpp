#include "plots/plots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <span>

#include "plots/chart.hpp"
#include "smcsim/metrics.hpp"

namespace smcsim::plots {
namespace {

using C = Channel;

// The samples of a trace within a time window: every plot reads its trace through one.
class View {
 public:
  View(const Trace& trace, const TimeWindow& window) : trace_(&trace), end_(trace.size()) {
    const auto t = trace[C::kT];
    if (window.t0) {
      begin_ =
          static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), *window.t0) - t.begin());
    }
    if (window.t1) {
      end_ = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), *window.t1) - t.begin());
    }
    end_ = std::max(begin_, end_);
  }
  [[nodiscard]] std::span<const double> operator[](C c) const {
    return (*trace_)[c].subspan(begin_, end_ - begin_);
  }
  [[nodiscard]] std::size_t size() const { return end_ - begin_; }
  [[nodiscard]] bool whole() const { return begin_ == 0 && end_ == trace_->size(); }
  // The window as a trace of its own (a copy unless it is the whole trace).
  [[nodiscard]] Trace copy() const {
    std::vector<std::vector<double>> columns(trace_->channel_count());
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const auto col = (*this)[static_cast<C>(c)];
      columns[c].assign(col.begin(), col.end());
    }
    return Trace::from_columns(columns);
  }
  [[nodiscard]] const Trace& trace() const { return *trace_; }

 private:
  const Trace* trace_;
  std::size_t begin_ = 0;
  std::size_t end_;
};

std::string number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g", v);
  return buffer;
}

// Per-sample signals evaluated lazily by the decimators: no temporary of trace size (a 1e6-sample
// trace would need 8 MB per derived series).
auto channel(const View& tr, C c) {
  return [s = tr[c]](std::size_t i) { return s[i]; };
}
auto difference(const View& tr, C a, C b) {
  return [x = tr[a], y = tr[b]](std::size_t i) { return x[i] - y[i]; };
}
auto tip_error(const View& tr) {
  return [x = tr[C::kX], y = tr[C::kY], xd = tr[C::kXd], yd = tr[C::kYd]](std::size_t i) {
    const double dx = xd[i] - x[i], dy = yd[i] - y[i];
    return std::sqrt(dx * dx + dy * dy);
  };
}
auto norm2(const View& tr, C a, C b) {
  return [x = tr[a], y = tr[b]](std::size_t i) { return std::sqrt(x[i] * x[i] + y[i] * y[i]); };
}
template <class F>
auto absolute(F f) {
  return [f](std::size_t i) { return std::abs(f(i)); };
}

// A time series decimated to the pixel columns of a panel `width` wide.
template <class Y>
Series timeline(const View& tr, const Y& y, double width, std::string name, const char* colour,
                bool dashed = false) {
  const auto t = tr[C::kT];
  const double t0 = t.empty() ? 0.0 : t.front(), t1 = t.empty() ? 1.0 : t.back();
  Series s;
  s.name = std::move(name);
  s.colour = colour;
  s.dashed = dashed;
  s.points =
      decimate_columns_by(t, y, t0, t1, static_cast<std::size_t>(std::max(50.0, width - 80)));
  return s;
}

Series circle_arc(double radius) {
  Series s;
  for (int k = 0; k <= 360; ++k) {
    const double a = 2.0 * std::numbers::pi * k / 360.0;
    s.points.push_back({radius * std::cos(a), radius * std::sin(a)});
  }
  s.width = 1.0;
  s.dashed = true;
  return s;
}

// `by_title`: a comparison, where each series is named after its job.
Chart workspace_chart(const std::vector<const View*>& traces,
                      const std::vector<const PlotContext*>& contexts, bool by_title) {
  Chart c;
  c.title = "Tip path";
  c.x_label = "x (m)";
  c.y_label = "y (m)";
  c.equal_aspect = true;
  c.tight_x = false;
  const PlotContext& first = *contexts.front();
  c.background.push_back(circle_arc(first.l1 + first.l2));
  if (first.l1 != first.l2) c.background.push_back(circle_arc(std::abs(first.l1 - first.l2)));
  const View& t0 = *traces.front();
  Series desired;
  desired.name = "desired";
  desired.colour = kPalette[6];
  desired.dashed = true;
  desired.points = decimate_path(t0[C::kXd], t0[C::kYd], 1500);
  c.series.push_back(desired);
  for (std::size_t i = 0; i < traces.size(); ++i) {
    Series actual;
    actual.name = by_title ? contexts[i]->title : "actual";
    actual.colour = kPalette[i % 6];
    actual.markers = true;
    actual.points = decimate_path((*traces[i])[C::kX], (*traces[i])[C::kY], 1500);
    c.series.push_back(std::move(actual));
  }
  return c;
}

Chart joint_chart(const View& tr, int joint, double width) {
  Chart c;
  c.title = joint == 0 ? "Joint 1" : "Joint 2";
  c.x_label = "t (s)";
  c.y_label = joint == 0 ? "q1 (rad)" : "q2 (rad)";
  c.series.push_back(timeline(tr, channel(tr, joint == 0 ? C::kQd1 : C::kQd2), width,
                              joint == 0 ? "q1 desired" : "q2 desired", kPalette[6], true));
  c.series.push_back(timeline(tr, channel(tr, joint == 0 ? C::kQ1 : C::kQ2), width,
                              joint == 0 ? "q1" : "q2", kPalette[joint == 0 ? 0 : 1]));
  return c;
}

Chart joint_error_chart(const View& tr, double width, bool log) {
  Chart c;
  c.title = "Joint tracking error";
  c.x_label = "t (s)";
  c.y_label = log ? "|q_d - q| (rad)" : "q_d - q (rad)";
  c.log_y = log;
  const auto e1 = difference(tr, C::kQd1, C::kQ1);
  const auto e2 = difference(tr, C::kQd2, C::kQ2);
  if (log) {
    c.series.push_back(timeline(tr, absolute(e1), width, "joint 1", kPalette[0]));
    c.series.push_back(timeline(tr, absolute(e2), width, "joint 2", kPalette[1]));
  } else {
    c.series.push_back(timeline(tr, e1, width, "joint 1", kPalette[0]));
    c.series.push_back(timeline(tr, e2, width, "joint 2", kPalette[1]));
  }
  return c;
}

Chart tip_error_chart(const std::vector<const View*>& traces,
                      const std::vector<const PlotContext*>& contexts, double width, bool log,
                      bool by_title) {
  Chart c;
  c.title = "Tip tracking error";
  c.x_label = "t (s)";
  c.y_label = "||x_d - x|| (m)";
  c.log_y = log;
  for (std::size_t i = 0; i < traces.size(); ++i) {
    c.series.push_back(timeline(*traces[i], tip_error(*traces[i]), width,
                                by_title ? contexts[i]->title : "tip",
                                kPalette[by_title ? i % 6 : 2]));
  }
  return c;
}

Chart torque_chart(const View& tr, const PlotContext& ctx, int joint, double width,
                   const std::string& name = "") {
  Chart c;
  c.title = joint == 0 ? "Torque, joint 1" : "Torque, joint 2";
  c.x_label = "t (s)";
  c.y_label = joint == 0 ? "tau1 (N·m)" : "tau2 (N·m)";
  // With an actuator or sensor section the command differs from the torque the arm receives:
  // drawn first, in grey, so that the applied torque lies over it.
  const bool command = tr.trace().has(C::kTauCmd2);
  if (command) {
    Series cmd = timeline(tr, channel(tr, joint == 0 ? C::kTauCmd1 : C::kTauCmd2), width,
                          joint == 0 ? "tau_cmd1 (command)" : "tau_cmd2 (command)", "#999999");
    cmd.width = 0.8;
    c.series.push_back(std::move(cmd));
  }
  // Chattering must look like chattering: thin lines, every column's extremes kept.
  const std::string applied = joint == 0 ? (command ? "tau1 (applied)" : "tau1")
                                         : (command ? "tau2 (applied)" : "tau2");
  Series s = timeline(tr, channel(tr, joint == 0 ? C::kTau1 : C::kTau2), width,
                      name.empty() ? applied : name, kPalette[joint == 0 ? 0 : 1]);
  s.width = 0.8;
  c.series.push_back(std::move(s));
  if (ctx.torque_ref) {
    const double v = (*ctx.torque_ref)[static_cast<std::size_t>(joint)];
    c.ref_lines.push_back({v, "+" + ctx.torque_ref_name + " = " + number(v) + " N·m"});
    c.ref_lines.push_back({-v, "-" + ctx.torque_ref_name + " = " + number(-v) + " N·m"});
  }
  return c;
}

Chart sliding_chart(const View& tr, const PlotContext& ctx, double width, bool log) {
  Chart c;
  c.title = "Sliding variable";
  c.x_label = "t (s)";
  c.y_label = "s (rad/s)";
  c.log_y = log;
  if (log) {
    c.series.push_back(timeline(tr, absolute(channel(tr, C::kS1)), width, "|s1|", kPalette[0]));
    c.series.push_back(timeline(tr, absolute(channel(tr, C::kS2)), width, "|s2|", kPalette[1]));
  } else {
    c.series.push_back(timeline(tr, channel(tr, C::kS1), width, "s1", kPalette[0]));
    c.series.push_back(timeline(tr, channel(tr, C::kS2), width, "s2", kPalette[1]));
  }
  c.series.push_back(timeline(tr, norm2(tr, C::kS1, C::kS2), width, "||s||", kPalette[6]));
  c.ref_lines.push_back({ctx.reach_threshold, "reach threshold"});
  const auto t = tr[C::kT];
  if (ctx.reaching_time && !t.empty() && *ctx.reaching_time >= t.front() &&
      *ctx.reaching_time <= t.back()) {
    c.ref_lines.push_back({*ctx.reaching_time, "reaching time", true});
  }
  return c;
}

Chart phase_chart(const View& tr, const PlotContext& ctx, int joint) {
  Chart c;
  c.title = joint == 0 ? "Phase plane, joint 1" : "Phase plane, joint 2";
  c.x_label = joint == 0 ? "q_e1 (rad)" : "q_e2 (rad)";
  c.y_label = joint == 0 ? "q_e1' (rad/s)" : "q_e2' (rad/s)";
  c.tight_x = false;
  const auto e = joint == 0 ? difference(tr, C::kQd1, C::kQ1) : difference(tr, C::kQd2, C::kQ2);
  const auto de =
      joint == 0 ? difference(tr, C::kDqd1, C::kDq1) : difference(tr, C::kDqd2, C::kDq2);
  Series s;
  s.name = "trajectory";
  s.colour = kPalette[joint == 0 ? 0 : 1];
  s.width = 1.0;
  s.markers = true;
  s.points = decimate_path_by(tr.size(), e, de, 1500);
  if (ctx.c) {
    double lo = 0.0, hi = 0.0;
    for (std::size_t i = 0; i < tr.size(); ++i) {
      lo = std::min(lo, e(i));
      hi = std::max(hi, e(i));
    }
    const double span = std::max(hi - lo, 1e-9);
    const double slope = (*ctx.c)[static_cast<std::size_t>(joint)];
    Series line;
    line.name = "sliding line q_e' = -c q_e";
    line.colour = "#666666";
    line.width = 1.0;
    line.dashed = true;
    line.fit = false;
    for (const double v : {lo - span, hi + span}) line.points.push_back({v, -slope * v});
    c.series.push_back(std::move(s));
    c.series.push_back(std::move(line));
  } else {
    c.series.push_back(std::move(s));
  }
  return c;
}

std::string hertz(double f) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g Hz", f);
  return buffer;
}

// The one-sided PSD of tau1 and tau2 (smcsim::torque_spectrum) on log-log axes, DC left out,
// decimated per pixel column of log f by maximum; values below 1e-10 of the peak (100 dB) are
// drawn at that floor so that round-off does not stretch the axis over 30 decades.
Chart spectrum_chart(const View& tr, const PlotContext& ctx, double width) {
  Chart c;
  c.title = "Torque spectrum";
  c.x_label = "f (Hz)";
  c.y_label = "PSD ((N·m)²/Hz)";
  c.log_x = true;
  c.log_y = true;
  const TorqueSpectrum sp = tr.whole() ? torque_spectrum(tr.trace()) : torque_spectrum(tr.copy());
  const std::size_t bins = sp.size();
  double peak = 0.0;
  for (std::size_t j = 1; j < bins; ++j) peak = std::max({peak, sp.psd1[j], sp.psd2[j]});
  const double floor = peak * 1e-10;
  const auto columns = static_cast<std::size_t>(std::max(50.0, width - 80));
  const double f_lo = sp.bin_width, f_hi = bins > 0 ? sp.frequency(bins - 1) : 0.0;
  for (int joint = 0; joint < 2; ++joint) {
    const std::vector<double>& psd = joint == 0 ? sp.psd1 : sp.psd2;
    Series s;
    s.name = joint == 0 ? "tau1" : "tau2";
    s.colour = kPalette[joint];
    s.width = 0.8;
    if (bins > 1) {
      s.points = decimate_log_columns_by(
          bins - 1, [&](std::size_t i) { return sp.frequency(i + 1); },
          [&](std::size_t i) { return std::max(psd[i + 1], floor); }, f_lo, f_hi, columns);
    }
    c.series.push_back(std::move(s));
  }
  c.ref_lines.push_back({ctx.chattering_cutoff, "cutoff " + hertz(ctx.chattering_cutoff), true});
  for (std::size_t joint = 0; joint < 2; ++joint) {
    if (const std::optional<double> f = ctx.predicted_frequency[joint]) {
      c.ref_lines.push_back(
          {*f, "predicted " + hertz(*f) + " (joint " + std::to_string(joint + 1) + ")", true});
    }
  }
  if (ctx.chattering_frequency && bins > 1) {
    const double f = *ctx.chattering_frequency;
    const auto j = static_cast<std::size_t>(
        std::clamp(std::round(f / sp.bin_width), 1.0, static_cast<double>(bins - 1)));
    Series mark;
    mark.name = "chattering_frequency " + hertz(f);
    mark.colour = kPalette[6];
    mark.line = false;
    mark.dots = true;
    mark.fit = false;
    mark.points.push_back({f, std::max({sp.psd1[j], sp.psd2[j], floor})});
    c.series.push_back(std::move(mark));
  }
  return c;
}

std::string header(const PlotContext& ctx, double width) {
  std::string out = "<text x=\"" + std::to_string(static_cast<int>(width / 2)) +
                    "\" y=\"24\" text-anchor=\"middle\" font-size=\"17\" font-weight=\"bold\" "
                    "fill=\"#111\">" +
                    xml_escape(ctx.title) + "</text>\n";
  std::string metrics;
  for (const std::string& m : ctx.key_metrics) metrics += (metrics.empty() ? "" : "   ") + m;
  out += "<text x=\"" + std::to_string(static_cast<int>(width / 2)) +
         "\" y=\"44\" text-anchor=\"middle\" font-size=\"12\" fill=\"#333\">" +
         xml_escape(metrics) + "</text>\n";
  return out;
}

// Charts stacked vertically over the whole width (x, y, width, height: the area they share).
std::string stack(const std::vector<Chart>& charts, double x, double y, double width,
                  double height) {
  std::string out;
  const double h = height / static_cast<double>(charts.size());
  for (std::size_t i = 0; i < charts.size(); ++i) {
    out += render_chart(charts[i], x, y + h * static_cast<double>(i), width, h);
  }
  return out;
}

// Two charts side by side when each gets 250 px, else one above the other.
std::string pair(const Chart& a, const Chart& b, double width, double height) {
  if (width >= 500.0)
    return render_chart(a, 0, 0, width / 2, height) +
           render_chart(b, width / 2, 0, width / 2, height);
  return stack({a, b}, 0, 0, width, height);
}

// tau1 above tau2 in one panel area: the chattering band of one would hide the other.
std::string torque_pair(const View& tr, const PlotContext& ctx, double x, double y, double width,
                        double height, const char* title) {
  Chart upper = torque_chart(tr, ctx, 0, width);
  Chart lower = torque_chart(tr, ctx, 1, width);
  upper.title = title;
  lower.title = "";
  const double h = std::round(height * 0.5 + 10.0);  // the upper one carries the title
  return render_chart(upper, x, y, width, h) + render_chart(lower, x, y + h, width, height - h);
}

std::string empty_note(const View& v, const TimeWindow& window) {
  if (v.size() > 0 || v.trace().empty()) return "";
  return " (no samples in [" + (window.t0 ? number(*window.t0) : "start") + ", " +
         (window.t1 ? number(*window.t1) : "end") + "] s)";
}

}  // namespace

std::string render_plot(std::string_view kind, const Trace& trace, const PlotContext& ctx,
                        int width, int height, bool log_scale, const TimeWindow& window) {
  const double w = width, h = height;
  const View tr(trace, window);
  const std::vector<const View*> traces{&tr};
  const std::vector<const PlotContext*> contexts{&ctx};
  std::string body;
  std::string title = ctx.title + ": " + std::string(kind) + empty_note(tr, window);
  if (kind == "workspace") {
    body = render_chart(workspace_chart(traces, contexts, false), 0, 0, w, h);
  } else if (kind == "joints") {
    body = stack({joint_chart(tr, 0, w), joint_chart(tr, 1, w)}, 0, 0, w, h);
  } else if (kind == "errors") {
    body = stack({joint_error_chart(tr, w, log_scale),
                  tip_error_chart(traces, contexts, w, log_scale, false)},
                 0, 0, w, h);
  } else if (kind == "torques") {
    body = stack({torque_chart(tr, ctx, 0, w), torque_chart(tr, ctx, 1, w)}, 0, 0, w, h);
  } else if (kind == "sliding") {
    body = render_chart(sliding_chart(tr, ctx, w, log_scale), 0, 0, w, h);
  } else if (kind == "spectrum") {
    body = render_chart(spectrum_chart(tr, ctx, w), 0, 0, w, h);
  } else if (kind == "phase") {
    body = pair(phase_chart(tr, ctx, 0), phase_chart(tr, ctx, 1), w, h);
  } else {  // dashboard: 3 x 2 panels under a header with the key metrics
    constexpr double kHeader = 56;
    const double pw = w / 3, ph = (h - kHeader) / 2;
    body = header(ctx, w);
    Chart joints = joint_chart(tr, 0, pw);
    joints.title = "Joints";
    joints.y_label = "q (rad)";
    for (Series& s : joint_chart(tr, 1, pw).series) joints.series.push_back(std::move(s));
    const Chart panels[6] = {workspace_chart(traces, contexts, false), joints,
                             joint_error_chart(tr, pw, log_scale),     Chart{},
                             sliding_chart(tr, ctx, pw, log_scale),    phase_chart(tr, ctx, 0)};
    for (int i = 0; i < 6; ++i) {
      const double px = pw * (i % 3), py = kHeader + ph * (i / 3);
      body += i == 3 ? torque_pair(tr, ctx, px, py, pw, ph, "Torques")
                     : render_chart(panels[i], px, py, pw, ph);
    }
    title = ctx.title + ": dashboard" + empty_note(tr, window);
  }
  return svg_document(w, h, title, body);
}

std::string render_compare(std::string_view kind, const std::vector<CompareItem>& items, int width,
                           int height, int joint, const TimeWindow& window) {
  const double w = width, h = height;
  std::vector<View> views;
  views.reserve(items.size());
  for (const CompareItem& item : items) views.emplace_back(*item.trace, window);
  std::vector<const View*> traces;
  std::vector<const PlotContext*> contexts;
  for (std::size_t i = 0; i < items.size(); ++i) {
    traces.push_back(&views[i]);
    contexts.push_back(&items[i].context);
  }
  std::string body;
  if (kind == "workspace") {
    body = render_chart(workspace_chart(traces, contexts, true), 0, 0, w, h);
  } else if (kind == "errors") {
    body = render_chart(tip_error_chart(traces, contexts, w, false, true), 0, 0, w, h);
  } else if (kind == "torques") {
    std::vector<Chart> charts;
    for (int j = 0; j < 2; ++j) {
      if (joint != 0 && joint != j + 1) continue;
      Chart c;
      c.title = j == 0 ? "Torque, joint 1" : "Torque, joint 2";
      c.x_label = "t (s)";
      c.y_label = j == 0 ? "tau1 (N·m)" : "tau2 (N·m)";
      for (std::size_t i = 0; i < items.size(); ++i) {
        Series s = timeline(views[i], channel(views[i], j == 0 ? C::kTau1 : C::kTau2), w,
                            items[i].context.title, kPalette[i % 8]);
        s.width = 0.8;
        c.series.push_back(std::move(s));
      }
      charts.push_back(std::move(c));
    }
    body = stack(charts, 0, 0, w, h);
  } else {
    Chart c;
    c.title = "||s||";
    c.x_label = "t (s)";
    c.y_label = "||s|| (rad/s)";
    c.log_y = true;
    for (std::size_t i = 0; i < items.size(); ++i) {
      Series s = timeline(views[i], norm2(views[i], C::kS1, C::kS2), w, items[i].context.title,
                          kPalette[i % 8]);
      s.width = 1.2;
      c.series.push_back(std::move(s));
    }
    body = render_chart(c, 0, 0, w, h);
  }
  return svg_document(w, h, "comparison: " + std::string(kind), body);
}

}  // namespace smcsim::plots
