#include "plots/sweep_plots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "plots/chart.hpp"

namespace smcsim::plots {
namespace {

constexpr const char* kFailedColour = "#D55E00";

std::string num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2f", v);
  return buffer;
}

std::string short_number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g", v);
  return buffer;
}

std::string failed_note(std::size_t failed) {
  return failed == 0 ? "" : " (" + std::to_string(failed) + " failed)";
}

const std::string& parameter_label(const SweepPlotInput& in, std::size_t i) {
  return i < in.parameter_labels.size() && !in.parameter_labels[i].empty() ? in.parameter_labels[i]
                                                                           : in.parameters.at(i);
}

const std::string& metric_label(const SweepPlotInput& in) {
  return in.metric_label.empty() ? in.metric : in.metric_label;
}

std::string line_plot(const SweepPlotInput& in, int width, int height, bool log_y) {
  Chart chart;
  chart.title = in.title;
  chart.x_label = parameter_label(in, 0);
  chart.y_label = metric_label(in);
  chart.log_y = log_y;
  chart.tight_x = false;
  // Values that are not numbers (controller objects, arrays): one category each, in order.
  const bool categorical = std::any_of(in.points.begin(), in.points.end(),
                                       [](const SweepPlotPoint& p) { return !p.x.at(0); });
  const auto x_of = [&](const SweepPlotPoint& p) -> double {
    if (!categorical) return *p.x[0];
    const auto at = std::find(chart.x_categories.begin(), chart.x_categories.end(), p.x_text.at(0));
    if (at != chart.x_categories.end()) return static_cast<double>(at - chart.x_categories.begin());
    chart.x_categories.push_back(p.x_text[0]);
    return static_cast<double>(chart.x_categories.size() - 1);
  };
  chart.log_x = !categorical && in.log_scale.at(0);
  Series ok;
  ok.name = in.metric;
  ok.dots = true;
  ok.line = !categorical;
  std::vector<Point> failed_x, done;
  for (const SweepPlotPoint& p : in.points) {
    const double x = x_of(p);
    if (p.failed) {
      failed_x.push_back({x, 0.0});
    } else if (p.metric && std::isfinite(*p.metric)) {
      done.push_back({x, *p.metric});
    }
  }
  std::stable_sort(done.begin(), done.end(), [](Point a, Point b) { return a.x < b.x; });
  ok.points = done;
  chart.series.push_back(ok);
  if (in.tau0_min && in.parameters[0] == "/controller/tau0") {
    chart.ref_lines.push_back({*in.tau0_min, "tau0_min (eq. 33)", true});
  }
  // A failed point has no metric to place it by: a dashed vertical at its parameter value, the
  // first one labelled.
  if (categorical) {
    Series failed;
    failed.name = failed_x.empty() ? "" : "failed";
    failed.colour = kFailedColour;
    failed.dots = true;
    failed.line = false;
    failed.fit = false;
    for (const Point& f : failed_x) failed.points.push_back({f.x, done.empty() ? 0.0 : done[0].y});
    if (!failed.points.empty()) chart.series.push_back(failed);
  } else {
    for (std::size_t i = 0; i < failed_x.size(); ++i) {
      chart.ref_lines.push_back({failed_x[i].x, i == 0 ? "failed" : "", true});
    }
  }
  chart.title += failed_note(failed_x.size());
  const std::string body = render_chart(chart, 0, 0, width, height);
  return svg_document(width, height, in.title, body);
}

// Viridis-like ramp (5 stops) from low (dark blue) to high (yellow).
std::string ramp(double f) {
  static constexpr double kStops[5][3] = {
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  f = std::clamp(f, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(f));
  const double t = f - i;
  char buffer[8];
  std::snprintf(
      buffer, sizeof buffer, "#%02x%02x%02x",
      static_cast<int>(std::lround(kStops[i][0] + t * (kStops[i + 1][0] - kStops[i][0]))),
      static_cast<int>(std::lround(kStops[i][1] + t * (kStops[i + 1][1] - kStops[i][1]))),
      static_cast<int>(std::lround(kStops[i][2] + t * (kStops[i + 1][2] - kStops[i][2]))));
  return buffer;
}

// Labels along a categorical axis `length` px long, every k-th one so that they do not
// overlap (widths along x, the font size along y).
std::size_t label_stride(const std::vector<std::string>& labels, double length, bool along_x,
                         double font) {
  const double slot = length / static_cast<double>(std::max<std::size_t>(1, labels.size()));
  for (std::size_t k = 1; k < labels.size(); ++k) {
    double need = 0.0;
    for (std::size_t i = 0; i < labels.size(); i += k) {
      need = std::max(need, along_x ? text_width(labels[i], font) + 6.0 : font * 1.3);
    }
    if (need <= slot * static_cast<double>(k)) return k;
  }
  return std::max<std::size_t>(1, labels.size());
}

std::string heatmap(const SweepPlotInput& in, int width, int height, bool log_y) {
  // Distinct values of each parameter in order of appearance (a grid lists them so).
  std::vector<std::string> xs, ys;
  for (const SweepPlotPoint& p : in.points) {
    if (std::find(xs.begin(), xs.end(), p.x_text.at(0)) == xs.end()) xs.push_back(p.x_text[0]);
    if (std::find(ys.begin(), ys.end(), p.x_text.at(1)) == ys.end()) ys.push_back(p.x_text[1]);
  }
  double lo = INFINITY, hi = -INFINITY;
  const auto scaled = [&](double v) { return log_y ? std::log10(v) : v; };
  for (const SweepPlotPoint& p : in.points) {
    if (!p.metric || !std::isfinite(*p.metric) || (log_y && *p.metric <= 0.0)) continue;
    lo = std::min(lo, scaled(*p.metric));
    hi = std::max(hi, scaled(*p.metric));
  }
  if (!(lo <= hi)) lo = 0.0, hi = 1.0;
  if (lo == hi) hi = lo + 1.0;
  const double tick_font = 10;
  double y_label_w = 0.0;
  for (const std::string& y : ys) y_label_w = std::max(y_label_w, text_width(y, tick_font));
  const double left = 22.0 + std::min(y_label_w, 0.25 * width) + 6.0;
  const double right = 95, top = 34, bottom = 56;
  const double pw = std::max(40.0, width - left - right),
               ph = std::max(40.0, height - top - bottom);
  const double cw = pw / static_cast<double>(xs.size()), ch = ph / static_cast<double>(ys.size());
  std::string out;
  out += "<text x=\"" + num(std::max(left + pw / 2, 4.0 + text_width(in.title, 14) / 2)) +
         "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" "
         "font-weight=\"bold\" fill=\"#222\">" +
         xml_escape(in.title) + "</text>\n";
  std::size_t failed = 0;
  for (const SweepPlotPoint& p : in.points) {
    const auto ix = std::find(xs.begin(), xs.end(), p.x_text[0]) - xs.begin();
    const auto iy = std::find(ys.begin(), ys.end(), p.x_text[1]) - ys.begin();
    const double x = left + static_cast<double>(ix) * cw;
    const double y = top + ph - static_cast<double>(iy + 1) * ch;  // first value at the bottom
    std::string fill = "#bdbdbd";
    std::string tip = p.x_text[0] + ", " + p.x_text[1] + ": ";
    if (p.failed) {
      ++failed;
      tip += "failed";
    } else if (p.metric && std::isfinite(*p.metric) && (!log_y || *p.metric > 0.0)) {
      fill = ramp((scaled(*p.metric) - lo) / (hi - lo));
      tip += short_number(*p.metric);
    } else {
      tip += "not run";
    }
    out += "<rect x=\"" + num(x) + "\" y=\"" + num(y) + "\" width=\"" + num(cw + 0.5) +
           "\" height=\"" + num(ch + 0.5) + "\" fill=\"" + fill + "\"><title>" + xml_escape(tip) +
           "</title></rect>\n";
  }
  // The parameter axes are categorical: every k-th value labelled, none overlapping.
  out += "<g class=\"chart\" data-size=\"" + num(width) + " " + num(height) +
         "\" transform=\"translate(0,0)\">\n<g class=\"xticks categorical\" font-size=\"" +
         num(tick_font) + "\" fill=\"#333\" text-anchor=\"middle\">\n";
  const std::size_t step_x = label_stride(xs, pw, true, tick_font);
  for (std::size_t i = 0; i < xs.size(); i += step_x) {
    const double room = std::min(cw * static_cast<double>(step_x) - 6.0,
                                 2.0 * (left + (static_cast<double>(i) + 0.5) * cw) - 4.0);
    out += "<text x=\"" + num(left + (static_cast<double>(i) + 0.5) * cw) + "\" y=\"" +
           num(top + ph + 14) + "\">" + xml_escape(shortened(xs[i], room, tick_font)) + "</text>\n";
  }
  out += "</g>\n<g class=\"yticks categorical\" font-size=\"" + num(tick_font) +
         "\" fill=\"#333\" text-anchor=\"end\">\n";
  const std::size_t step_y = label_stride(ys, ph, false, tick_font);
  for (std::size_t i = 0; i < ys.size(); i += step_y) {
    out += "<text x=\"" + num(left - 5) + "\" y=\"" +
           num(top + ph - (static_cast<double>(i) + 0.5) * ch + 3.5) + "\">" +
           xml_escape(shortened(ys[i], left - 28.0, tick_font)) + "</text>\n";
  }
  out += "</g>\n</g>\n";
  out += "<text x=\"" + num(left + pw / 2) + "\" y=\"" + num(top + ph + 34) +
         "\" text-anchor=\"middle\" font-size=\"12\" fill=\"#222\">" +
         xml_escape(parameter_label(in, 0)) + "</text>\n";
  out += "<text transform=\"translate(14," + num(top + ph / 2) +
         ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\" fill=\"#222\">" +
         xml_escape(parameter_label(in, 1)) + "</text>\n";
  // Colour bar with round ticks of the metric.
  const double bx = left + pw + 14, bw = 14;
  for (int k = 0; k < 50; ++k) {
    const double f = (k + 0.5) / 50.0;
    out += "<rect x=\"" + num(bx) + "\" y=\"" + num(top + ph * (1.0 - (k + 1) / 50.0)) +
           "\" width=\"" + num(bw) + "\" height=\"" + num(ph / 50.0 + 0.5) + "\" fill=\"" +
           ramp(f) + "\"/>\n";
  }
  const AxisTicks bar = axis_ticks({.lo = log_y ? std::pow(10.0, lo) : lo,
                                    .hi = log_y ? std::pow(10.0, hi) : hi,
                                    .length = ph,
                                    .horizontal = false,
                                    .log = log_y,
                                    .min_ticks = height < 150 ? 3 : 4,
                                    .font = 10,
                                    .before = 6,
                                    .after = 8});
  out += "<g class=\"chart\" data-size=\"" + num(width) + " " + num(height) +
         "\" transform=\"translate(0,0)\" data-axes=\"y\">\n<g class=\"yticks\" font-size=\"" +
         num(bar.font) + "\" fill=\"#333\" text-anchor=\"start\">\n";
  for (std::size_t k = 0; k < bar.values.size(); ++k) {
    const double y = top + ph - bar.offset_of(bar.values[k], ph);
    out += "<text x=\"" + num(bx + bw + 4) + "\" y=\"" + num(y + 0.35 * bar.font) + "\">" +
           xml_escape(shortened(bar.labels[k], right - bw - 18, bar.font)) + "</text>\n";
  }
  out += "</g>\n</g>\n<text x=\"" + num(bx + bw) + "\" y=\"" + num(top - 6) +
         "\" text-anchor=\"end\" font-size=\"11\" fill=\"#222\">" +
         xml_escape(metric_label(in) + bar.note) + "</text>\n";
  if (failed > 0) {
    out += "<text x=\"" + num(left) + "\" y=\"" + num(height - 6.0) +
           "\" font-size=\"10\" fill=\"" + kFailedColour +
           "\">grey cells: " + std::to_string(failed) + " failed points</text>\n";
  }
  return svg_document(width, height, in.title, out);
}

std::string histogram(const SweepPlotInput& in, int width, int height, bool log_y) {
  // With log_y the bins are even in log10 of the metric, on a log metric axis.
  std::vector<double> v;
  std::size_t failed = 0;
  for (const SweepPlotPoint& p : in.points) {
    if (p.failed) ++failed;
    if (p.metric && std::isfinite(*p.metric) && (!log_y || *p.metric > 0.0)) {
      v.push_back(log_y ? std::log10(*p.metric) : *p.metric);
    }
  }
  const auto unscaled = [&](double x) { return log_y ? std::pow(10.0, x) : x; };
  Chart chart;
  chart.title = in.title + failed_note(failed);
  chart.x_label = metric_label(in);
  chart.y_label = "points";
  chart.tight_x = false;
  chart.log_x = log_y;
  Series bars;
  bars.name = "";
  if (!v.empty()) {
    const auto [mn, mx] = std::minmax_element(v.begin(), v.end());
    // Sturges' rule, at least 5 bins.
    const auto bins = static_cast<std::size_t>(
        std::max(5.0, std::ceil(std::log2(static_cast<double>(v.size())) + 1.0)));
    const double lo = *mn, hi = *mx > *mn ? *mx : *mn + 1.0;
    const double w = (hi - lo) / static_cast<double>(bins);
    std::vector<double> count(bins, 0.0);
    for (const double x : v) {
      count[std::min(bins - 1, static_cast<std::size_t>((x - lo) / w))] += 1.0;
    }
    bars.points.push_back({unscaled(lo), 0.0});
    for (std::size_t b = 0; b < bins; ++b) {
      bars.points.push_back({unscaled(lo + w * static_cast<double>(b)), count[b]});
      bars.points.push_back({unscaled(lo + w * static_cast<double>(b + 1)), count[b]});
    }
    bars.points.push_back({unscaled(hi), 0.0});
  }
  chart.series.push_back(bars);
  if (in.target) chart.ref_lines.push_back({*in.target, "target", true});
  return svg_document(width, height, in.title, render_chart(chart, 0, 0, width, height));
}

std::string search_plot(const SweepPlotInput& in, int width, int height) {
  Chart chart;
  chart.title = in.title;
  chart.x_label = "evaluation";
  chart.y_label = parameter_label(in, 0);
  chart.tight_x = false;
  Series met;
  met.name =
      "meets " + metric_label(in) + " <= " + (in.target ? short_number(*in.target) : "target");
  met.dots = true;
  met.line = false;
  met.colour = kPalette[2];
  Series missed;
  missed.name = "does not meet it";
  missed.dots = true;
  missed.line = false;
  missed.colour = kFailedColour;
  Series path;
  path.name = "";
  path.colour = "#9a9a9a";
  path.width = 1.0;
  for (std::size_t i = 0; i < in.points.size(); ++i) {
    const SweepPlotPoint& p = in.points[i];
    if (!p.x.at(0)) continue;
    const Point pt{static_cast<double>(i), *p.x[0]};
    path.points.push_back(pt);
    const bool meets = p.metric && in.target && *p.metric <= *in.target;
    (meets ? met : missed).points.push_back(pt);
  }
  chart.series.push_back(path);
  chart.series.push_back(met);
  chart.series.push_back(missed);
  if (in.found) chart.ref_lines.push_back({*in.found, "found " + short_number(*in.found), false});
  if (in.tau0_min && in.parameters[0] == "/controller/tau0") {
    chart.ref_lines.push_back({*in.tau0_min, "tau0_min (eq. 33)", false});
  }
  return svg_document(width, height, in.title, render_chart(chart, 0, 0, width, height));
}

// Five colour bins over the designs' colour values, as ramp colours with their ranges.
struct ColourBins {
  double lo = 0.0, hi = 1.0;
  static constexpr std::size_t kBins = 5;
  [[nodiscard]] std::size_t bin(double v) const {
    if (!(hi > lo)) return 0;
    const double f = std::floor((v - lo) / (hi - lo) * static_cast<double>(kBins));
    return static_cast<std::size_t>(std::clamp(f, 0.0, static_cast<double>(kBins - 1)));
  }
  [[nodiscard]] static std::string colour(std::size_t b) {
    return ramp((static_cast<double>(b) + 0.5) / static_cast<double>(kBins));
  }
  [[nodiscard]] std::string label(const std::string& name, std::size_t b) const {
    const double w = (hi - lo) / static_cast<double>(kBins);
    return name + " " + short_number(lo + w * static_cast<double>(b)) + "-" +
           short_number(lo + w * static_cast<double>(b + 1));
  }
};

ColourBins colour_bins(const std::vector<StudyPlotDesign>& designs) {
  ColourBins bins{INFINITY, -INFINITY};
  for (const StudyPlotDesign& d : designs) {
    if (!d.feasible || !d.colour || !std::isfinite(*d.colour)) continue;
    bins.lo = std::min(bins.lo, *d.colour);
    bins.hi = std::max(bins.hi, *d.colour);
  }
  if (!(bins.lo <= bins.hi)) bins = ColourBins{};
  return bins;
}

// The bins' colours, made once: a Series keeps a pointer to its colour.
const std::vector<std::string>& bin_colours() {
  static const std::vector<std::string> colours = [] {
    std::vector<std::string> c;
    for (std::size_t b = 0; b < ColourBins::kBins; ++b) c.push_back(ColourBins::colour(b));
    return c;
  }();
  return colours;
}

}  // namespace

std::string render_convergence(const std::string& title, const std::string& y_label,
                               const std::vector<Point>& points, int width, int height) {
  Chart chart;
  chart.title = title;
  chart.x_label = "simulations";
  chart.y_label = y_label;
  chart.tight_x = false;
  Series s;
  s.name = y_label;
  s.dots = true;
  s.points = points;
  chart.series.push_back(s);
  return svg_document(width, height, title, render_chart(chart, 0, 0, width, height));
}

std::string render_pareto(const std::string& title, const std::string& x_label,
                          const std::string& y_label, const std::string& colour_label,
                          const std::vector<StudyPlotDesign>& designs, int width, int height) {
  Chart chart;
  chart.title = title;
  chart.x_label = x_label;
  chart.y_label = y_label;
  chart.tight_x = false;
  const ColourBins bins = colour_bins(designs);
  const std::vector<std::string>& colours = bin_colours();
  Series infeasible;
  infeasible.name = "infeasible";
  infeasible.colour = "#bdbdbd";
  infeasible.dots = true;
  infeasible.line = false;
  infeasible.fit = false;  // the axes show the feasible designs; wild infeasible ones are clipped
  std::vector<Series> binned(ColourBins::kBins);
  for (std::size_t b = 0; b < ColourBins::kBins; ++b) {
    binned[b].name = bins.label(colour_label, b);
    binned[b].colour = colours[b].c_str();
    binned[b].dots = true;
    binned[b].line = false;
  }
  Series front;
  front.name = "Pareto front";
  front.colour = kPalette[6];
  front.width = 1.5;
  front.dots = true;
  for (const StudyPlotDesign& d : designs) {
    if (d.axes.size() < 2 || !d.axes[0] || !d.axes[1] || !std::isfinite(*d.axes[0]) ||
        !std::isfinite(*d.axes[1])) {
      continue;
    }
    const Point p{*d.axes[0], *d.axes[1]};
    if (!d.feasible) {
      infeasible.points.push_back(p);
      continue;
    }
    binned[bins.bin(d.colour.value_or(bins.lo))].points.push_back(p);
    if (d.front) front.points.push_back(p);
  }
  std::sort(front.points.begin(), front.points.end(), [](Point a, Point b) { return a.x < b.x; });
  // Objectives such as torque_variation span decades across a study: a log axis when the
  // feasible values are positive and spread over more than two.
  const auto spans_decades = [&](bool x) {
    double lo = INFINITY, hi = 0.0;
    for (const Series& b : binned) {
      for (const Point& p : b.points) {
        const double v = x ? p.x : p.y;
        if (!(v > 0.0)) return false;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
    return hi > 100.0 * lo;
  };
  chart.log_x = spans_decades(true);
  chart.log_y = spans_decades(false);
  if (!infeasible.points.empty()) chart.series.push_back(infeasible);
  for (Series& b : binned) {
    if (!b.points.empty()) chart.series.push_back(std::move(b));
  }
  chart.series.push_back(front);
  return svg_document(width, height, title, render_chart(chart, 0, 0, width, height));
}

std::string render_designs(const std::string& title, const std::vector<std::string>& axes,
                           const std::vector<bool>& log_axes, const std::string& colour_label,
                           const std::vector<StudyPlotDesign>& designs, int width, int height) {
  const std::size_t m = axes.size();
  // Range of each axis over the designs, in the axis' scale.
  std::vector<double> lo(m, INFINITY), hi(m, -INFINITY);
  const auto scaled = [&](std::size_t a, double v) {
    return log_axes[a] ? (v > 0.0 ? std::log10(v) : NAN) : v;
  };
  for (const StudyPlotDesign& d : designs) {
    for (std::size_t a = 0; a < m && a < d.axes.size(); ++a) {
      if (!d.axes[a] || !std::isfinite(scaled(a, *d.axes[a]))) continue;
      lo[a] = std::min(lo[a], scaled(a, *d.axes[a]));
      hi[a] = std::max(hi[a], scaled(a, *d.axes[a]));
    }
  }
  const double left = 100, right = 100, top = 40, bottom = 76;
  const double pw = std::max(40.0, width - left - right),
               ph = std::max(40.0, height - top - bottom);
  const auto ax = [&](std::size_t a) {
    return m == 1 ? left + pw / 2 : left + pw * static_cast<double>(a) / static_cast<double>(m - 1);
  };
  // Round ticks over each axis' range (a constant one widened around its value).
  std::vector<AxisTicks> ticks;
  for (std::size_t a = 0; a < m; ++a) {
    const bool known = std::isfinite(lo[a]);
    ticks.push_back(axis_ticks({.lo = !known        ? 1.0
                                      : log_axes[a] ? std::pow(10.0, lo[a])
                                                    : lo[a],
                                .hi = !known        ? 10.0
                                      : log_axes[a] ? std::pow(10.0, hi[a])
                                                    : hi[a],
                                .length = ph,
                                .horizontal = false,
                                .log = log_axes[a],
                                .min_ticks = height < 150 ? 3 : 4,
                                .font = 10,
                                .before = 6,
                                .after = 8}));
  }
  const auto ay = [&](std::size_t a, double v) { return top + ph - ticks[a].offset_of(v, ph); };
  const ColourBins bins = colour_bins(designs);
  std::string out;
  out += "<text x=\"" + num(width / 2.0) +
         "\" y=\"22\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\" "
         "fill=\"#222\">" +
         xml_escape(title) + "</text>\n";
  const auto line = [&](const StudyPlotDesign& d, const std::string& colour, double w,
                        double opacity) {
    std::string points;
    for (std::size_t a = 0; a < m && a < d.axes.size(); ++a) {
      if (!d.axes[a] || !std::isfinite(scaled(a, *d.axes[a]))) continue;
      points += num(ax(a)) + "," + num(ay(a, *d.axes[a])) + " ";
    }
    if (points.empty()) return;
    out += "<polyline fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"" + num(w) +
           "\" stroke-opacity=\"" + num(opacity) + "\" points=\"" + points + "\"><title>point " +
           std::to_string(d.n) + "</title></polyline>\n";
  };
  // Infeasible behind, then feasible, then the front on top.
  for (const StudyPlotDesign& d : designs) {
    if (!d.feasible) line(d, "#bdbdbd", 1.0, 0.5);
  }
  for (const StudyPlotDesign& d : designs) {
    if (d.feasible && !d.front)
      line(d, bins.colour(bins.bin(d.colour.value_or(bins.lo))), 1.2, 0.8);
  }
  for (const StudyPlotDesign& d : designs) {
    if (d.feasible && d.front) line(d, kPalette[6], 2.5, 1.0);
  }
  // Each axis with its round ticks, labelled to its right.
  const double room = m > 1 ? pw / static_cast<double>(m - 1) - 10.0 : right - 10.0;
  for (std::size_t a = 0; a < m; ++a) {
    out += "<line x1=\"" + num(ax(a)) + "\" y1=\"" + num(top) + "\" x2=\"" + num(ax(a)) +
           "\" y2=\"" + num(top + ph) + "\" stroke=\"#444\" stroke-width=\"1\"/>\n";
    out += "<g class=\"chart\" data-size=\"" + num(width) + " " + num(height) +
           "\" transform=\"translate(0,0)\" data-axes=\"y\">\n<g class=\"yticks\" font-size=\"" +
           num(ticks[a].font) +
           // A white halo keeps the labels readable over the designs' lines.
           "\" fill=\"#333\" stroke=\"#ffffff\" stroke-width=\"3\" paint-order=\"stroke\" "
           "text-anchor=\"start\">\n";
    for (std::size_t k = 0; k < ticks[a].values.size(); ++k) {
      const double y = ay(a, ticks[a].values[k]);
      out += "<line x1=\"" + num(ax(a) - 3) + "\" y1=\"" + num(y) + "\" x2=\"" + num(ax(a) + 3) +
             "\" y2=\"" + num(y) + "\" stroke=\"#444\" stroke-width=\"1\"/><text x=\"" +
             num(ax(a) + 5) + "\" y=\"" + num(y + 0.35 * ticks[a].font) + "\">" +
             xml_escape(ticks[a].labels[k]) + "</text>\n";
    }
    out += "</g>\n</g>\n";
    out += "<text x=\"" + num(ax(a)) + "\" y=\"" + num(top + ph + 18 + (a % 2 == 0 ? 0.0 : 13.0)) +
           "\" text-anchor=\"middle\" font-size=\"11\" fill=\"#333\">" +
           xml_escape(
               shortened(axes[a] + ticks[a].note + (log_axes[a] ? " (log)" : ""), 2.0 * room, 11)) +
           "</text>\n";
  }
  // The colour scale of the feasible designs, as a bar with its ends.
  const double ly = height - 12.0;
  std::string legend = "black: ";
  legend += designs.empty() ? "" : "best or front; grey: infeasible";
  if (std::any_of(designs.begin(), designs.end(),
                  [](const StudyPlotDesign& d) { return d.feasible; })) {
    // The bar starts where the label ends.
    const std::string low = colour_label + " " + short_number(bins.lo);
    const double bar = left + text_width(low, 10) + 6.0;
    out += "<text x=\"" + num(left) + "\" y=\"" + num(ly) + "\" font-size=\"10\" fill=\"#333\">" +
           xml_escape(low) + "</text>\n";
    for (std::size_t b = 0; b < ColourBins::kBins; ++b) {
      out += "<rect x=\"" + num(bar + 16.0 * static_cast<double>(b)) + "\" y=\"" + num(ly - 9) +
             "\" width=\"16\" height=\"10\" fill=\"" + ColourBins::colour(b) + "\"/>\n";
    }
    out += "<text x=\"" + num(bar + 84.0) + "\" y=\"" + num(ly) +
           "\" font-size=\"10\" fill=\"#333\">" + short_number(bins.hi) + "</text>\n";
  } else {
    legend = "no feasible design yet; grey: infeasible";
  }
  out += "<text x=\"" + num(width - right) + "\" y=\"" + num(ly) +
         "\" text-anchor=\"end\" font-size=\"10\" fill=\"#222\">" + xml_escape(legend) +
         "</text>\n";
  return svg_document(width, height, title, out);
}

std::string render_sweep_plot(const SweepPlotInput& input, int width, int height, bool log_y) {
  if (input.mode == "random") return histogram(input, width, height, log_y);
  if (input.mode == "search") return search_plot(input, width, height);
  if (input.parameters.size() >= 2) return heatmap(input, width, height, log_y);
  return line_plot(input, width, height, log_y);
}

}  // namespace smcsim::plots
