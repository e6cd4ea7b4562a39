#include "plots/chart.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>

namespace smcsim::plots {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Pixel coordinates with one decimal: enough for a crisp line, short in the file.
void put(std::string& out, double v) {
  char buffer[32];
  const auto [end, ec] =
      std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::fixed, 1);
  out.append(buffer, end);
}

std::string num(double v) {
  std::string s;
  put(s, v);
  return s;
}

struct Range {
  double lo = kInf;
  double hi = -kInf;
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  [[nodiscard]] bool empty() const { return lo > hi; }
};

// Widens a degenerate or empty range so that it can be drawn.
Range drawable(Range r, bool log) {
  if (r.empty()) return log ? Range{1e-3, 1.0} : Range{-1.0, 1.0};
  if (r.lo == r.hi) {
    if (log) return {r.lo / 10.0, r.hi * 10.0};
    const double d = r.lo == 0.0 ? 1.0 : std::abs(r.lo) * 0.1;
    return {r.lo - d, r.hi + d};
  }
  return r;
}

struct Axis {
  double lo, hi;  // data range shown
  double p0, p1;  // pixel positions of lo and hi
  bool log = false;
  [[nodiscard]] double map(double v) const {
    if (log) {
      const double l = std::log10(std::max(v, lo));
      return p0 + (l - std::log10(lo)) / (std::log10(hi) - std::log10(lo)) * (p1 - p0);
    }
    return p0 + (v - lo) / (hi - lo) * (p1 - p0);
  }
};

std::vector<double> log_ticks(double lo, double hi, int max_ticks) {
  const int k0 = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  const int k1 = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  std::vector<double> ticks;
  if (k1 - k0 <= 1) {
    for (int k = k0; k <= k1; ++k) {
      for (const double m : {1.0, 2.0, 5.0}) {
        const double v = m * std::pow(10.0, k);
        if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) ticks.push_back(v);
      }
    }
    return ticks;
  }
  // Only decades inside [lo, hi]: a tight log axis (a spectrum, a log-spaced sweep) does not
  // start on a decade, and Axis::map would draw the decade below lo at lo.
  const int every = std::max(1, (k1 - k0 + max_ticks - 1) / max_ticks);
  for (int k = k0; k <= k1; k += every) {
    const double v = std::pow(10.0, k);
    if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) ticks.push_back(v);
  }
  return ticks;
}

std::string log_label(double v) {
  const int k = static_cast<int>(std::lround(std::log10(v)));
  if (std::abs(v - std::pow(10.0, k)) < 1e-9 * v && (k < -2 || k > 3)) {
    return "1e" + std::to_string(k);
  }
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g", v);
  return buffer;
}

void polyline(std::string& out, const std::vector<Point>& pts, const Axis& ax, const Axis& ay,
              const char* colour, double width, bool dashed, const std::string& clip) {
  if (pts.empty()) return;
  out += "<polyline fill=\"none\" stroke=\"";
  out += colour;
  out += "\" stroke-width=\"" + num(width) + "\" stroke-linejoin=\"round\"";
  if (dashed) out += " stroke-dasharray=\"6 4\"";
  out += " clip-path=\"url(#" + clip + ")\" points=\"";
  double last_x = kInf, last_y = kInf;
  for (const Point& p : pts) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    const double px = std::round(ax.map(p.x) * 10.0) / 10.0;
    const double py = std::round(ay.map(p.y) * 10.0) / 10.0;
    if (px == last_x && py == last_y) continue;  // same pixel tenth: invisible
    put(out, px);
    out += ',';
    put(out, py);
    out += ' ';
    last_x = px;
    last_y = py;
  }
  out += "\"/>\n";
}

// Width of a label in pixels at `size`, for layout (DejaVu Sans averages ~0.6 em).
double text_width(const std::string& s, double size) {
  std::size_t chars = 0;
  for (const char c : s) chars += (static_cast<unsigned char>(c) & 0xC0) != 0x80 ? 1 : 0;
  return static_cast<double>(chars) * size * 0.6;
}

}  // namespace

double nice_step(double lo, double hi, int max_ticks) {
  const double span = hi - lo;
  max_ticks = std::max(max_ticks, 2);
  if (!(span > 0.0) || !std::isfinite(span)) return 1.0;
  const double magnitude = std::pow(10.0, std::floor(std::log10(span / max_ticks)));
  for (const double m : {1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0}) {
    const double step = m * magnitude;
    const double count = std::floor(hi / step + 1e-9) - std::ceil(lo / step - 1e-9) + 1.0;
    if (count <= max_ticks) return step;
  }
  return 100.0 * magnitude;
}

std::vector<double> nice_ticks(double lo, double hi, int max_ticks) {
  const Range r = drawable(Range{std::min(lo, hi), std::max(lo, hi)}, false);
  const double step = nice_step(r.lo, r.hi, max_ticks);
  std::vector<double> ticks;
  const double first = std::ceil(r.lo / step - 1e-9);
  const double last = std::floor(r.hi / step + 1e-9);
  for (double k = first; k <= last; k += 1.0) {
    const double v = k * step;
    ticks.push_back(std::abs(v) < step * 1e-9 ? 0.0 : v);
  }
  return ticks;
}

std::string tick_label(double value, double step) {
  const double a = std::abs(value);
  char buffer[32];
  if (a != 0.0 && (a >= 1e6 || a < 1e-4 || step < 1e-4)) {
    std::snprintf(buffer, sizeof buffer, "%.3g", value);
    return buffer;
  }
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value == 0.0 ? 0.0 : value);
  return buffer;
}

std::vector<Point> decimate_columns(std::span<const double> x, std::span<const double> y, double x0,
                                    double x1, std::size_t columns) {
  const std::size_t n = std::min(x.size(), y.size());
  return decimate_columns_by(
      x.first(n), [y](std::size_t i) { return y[i]; }, x0, x1, columns);
}

std::vector<Point> decimate_path(std::span<const double> x, std::span<const double> y,
                                 std::size_t buckets) {
  return decimate_path_by(
      std::min(x.size(), y.size()), [x](std::size_t i) { return x[i]; },
      [y](std::size_t i) { return y[i]; }, buckets);
}

std::string xml_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        if (c < 0x20 && c != '\t' && c != '\n') {
          out += ' ';  // not allowed in XML 1.0
        } else if (c < 0x80) {
          out += static_cast<char>(c);
        } else {
          // Copy a well-formed UTF-8 sequence; replace anything else.
          const int len = c >= 0xF0 && c < 0xF5 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 && c < 0xE0 ? 2 : 0;
          bool ok = len > 0 && i + static_cast<std::size_t>(len) <= text.size();
          for (int k = 1; ok && k < len; ++k) {
            ok = (static_cast<unsigned char>(text[i + static_cast<std::size_t>(k)]) & 0xC0) == 0x80;
          }
          if (ok) {
            out.append(text, i, static_cast<std::size_t>(len));
            i += static_cast<std::size_t>(len) - 1;
          } else {
            out += "\xEF\xBF\xBD";
          }
        }
    }
  }
  return out;
}

std::string svg_document(double width, double height, const std::string& title,
                         const std::string& content) {
  std::string out = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  out += "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" + num(width) +
         "\" height=\"" + num(height) + "\" viewBox=\"0 0 " + num(width) + " " + num(height) +
         "\" font-family=\"DejaVu Sans, Verdana, Arial, sans-serif\">\n";
  out += "<title>" + xml_escape(title) + "</title>\n";
  out += "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  out += content;
  out += "</svg>\n";
  return out;
}

std::string render_chart(const Chart& chart, double x, double y, double width, double height) {
  constexpr double kLeft = 66, kRight = 14, kTop = 30, kBottom = 44;
  const double pw = std::max(40.0, width - kLeft - kRight);
  const double ph = std::max(40.0, height - kTop - kBottom);

  Range rx, ry;
  // The data decide the view; background lines (workspace arcs, sliding lines) show where
  // they cross it.
  for (const Series& s : chart.series) {
    if (!s.fit) continue;
    for (const Point& p : s.points) {
      if (!chart.log_x || p.x > 0.0) rx.add(p.x);
      if (!chart.log_y || p.y > 0.0) ry.add(p.y);
    }
  }
  for (const RefLine& r : chart.ref_lines) {
    if (r.vertical && (!chart.log_x || r.value > 0.0))
      rx.add(r.value);
    else if (r.vertical)
      continue;
    else if (!chart.log_y || r.value > 0.0)
      ry.add(r.value);
  }
  rx = drawable(rx, chart.log_x);
  ry = drawable(ry, chart.log_y);
  const int max_x_ticks = std::clamp(static_cast<int>(pw / 75.0), 2, 10);
  const int max_y_ticks = std::clamp(static_cast<int>(ph / 38.0), 2, 10);

  if (chart.equal_aspect) {
    const double units = std::max((rx.hi - rx.lo) / pw, (ry.hi - ry.lo) / ph) * 1.06;
    const double cx = 0.5 * (rx.lo + rx.hi), cy = 0.5 * (ry.lo + ry.hi);
    rx = {cx - 0.5 * units * pw, cx + 0.5 * units * pw};
    ry = {cy - 0.5 * units * ph, cy + 0.5 * units * ph};
  } else {
    if (!chart.tight_x && !chart.log_x) {
      const double sx = nice_step(rx.lo, rx.hi, max_x_ticks);
      rx = {std::floor(rx.lo / sx + 1e-9) * sx, std::ceil(rx.hi / sx - 1e-9) * sx};
    }
    if (chart.log_y) {
      ry = {std::pow(10.0, std::floor(std::log10(ry.lo) + 1e-9)),
            std::pow(10.0, std::ceil(std::log10(ry.hi) - 1e-9))};
      if (ry.lo == ry.hi) ry.hi = ry.lo * 10.0;
    } else {
      const double sy = nice_step(ry.lo, ry.hi, max_y_ticks);
      ry = {std::floor(ry.lo / sy + 1e-9) * sy, std::ceil(ry.hi / sy - 1e-9) * sy};
    }
  }
  const Axis ax{rx.lo, rx.hi, kLeft, kLeft + pw, chart.log_x};
  const Axis ay{ry.lo, ry.hi, kTop + ph, kTop, chart.log_y};
  const std::string clip =
      "clip" + std::to_string(static_cast<long>(x)) + "_" + std::to_string(static_cast<long>(y));

  std::string out;
  out.reserve(64 * 1024);
  out += "<g transform=\"translate(" + num(x) + "," + num(y) + ")\">\n";
  out += "<defs><clipPath id=\"" + clip + "\"><rect x=\"" + num(kLeft) + "\" y=\"" + num(kTop) +
         "\" width=\"" + num(pw) + "\" height=\"" + num(ph) + "\"/></clipPath></defs>\n";
  out += "<text x=\"" + num(kLeft + pw / 2) +
         "\" y=\"19\" text-anchor=\"middle\" font-size=\"14\" " +
         "font-weight=\"bold\" fill=\"#222\">" + xml_escape(chart.title) + "</text>\n";

  // Grid and tick labels.
  const std::vector<double> xt =
      chart.log_x ? log_ticks(rx.lo, rx.hi, max_x_ticks) : nice_ticks(rx.lo, rx.hi, max_x_ticks);
  const double x_step = chart.log_x ? 1.0 : nice_step(rx.lo, rx.hi, max_x_ticks);
  const std::vector<double> yt =
      chart.log_y ? log_ticks(ry.lo, ry.hi, max_y_ticks) : nice_ticks(ry.lo, ry.hi, max_y_ticks);
  const double y_step = chart.log_y ? 1.0 : nice_step(ry.lo, ry.hi, max_y_ticks);
  out += "<g stroke=\"#e3e3e3\" stroke-width=\"1\">\n";
  for (const double t : xt) {
    out += "<line x1=\"" + num(ax.map(t)) + "\" y1=\"" + num(kTop) + "\" x2=\"" + num(ax.map(t)) +
           "\" y2=\"" + num(kTop + ph) + "\"/>\n";
  }
  for (const double t : yt) {
    out += "<line x1=\"" + num(kLeft) + "\" y1=\"" + num(ay.map(t)) + "\" x2=\"" + num(kLeft + pw) +
           "\" y2=\"" + num(ay.map(t)) + "\"/>\n";
  }
  out += "</g>\n<g font-size=\"11\" fill=\"#333\">\n";
  for (const double t : xt) {
    out += "<text x=\"" + num(ax.map(t)) + "\" y=\"" + num(kTop + ph + 15) +
           "\" text-anchor=\"middle\">" + (chart.log_x ? log_label(t) : tick_label(t, x_step)) +
           "</text>\n";
  }
  for (const double t : yt) {
    out += "<text x=\"" + num(kLeft - 5) + "\" y=\"" + num(ay.map(t) + 4) +
           "\" text-anchor=\"end\">" + (chart.log_y ? log_label(t) : tick_label(t, y_step)) +
           "</text>\n";
  }
  out += "</g>\n";
  out += "<text x=\"" + num(kLeft + pw / 2) + "\" y=\"" + num(kTop + ph + 34) +
         "\" text-anchor=\"middle\" font-size=\"12\" fill=\"#222\">" + xml_escape(chart.x_label) +
         "</text>\n";
  out += "<text transform=\"translate(14," + num(kTop + ph / 2) +
         ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\" fill=\"#222\">" +
         xml_escape(chart.y_label) + "</text>\n";

  for (const Series& s : chart.background) {
    polyline(out, s.points, ax, ay, "#9a9a9a", s.width, s.dashed, clip);
  }
  for (const RefLine& r : chart.ref_lines) {
    if (chart.log_y && !r.vertical && r.value <= 0.0) continue;
    if (chart.log_x && r.vertical && r.value <= 0.0) continue;
    const double p = r.vertical ? ax.map(r.value) : ay.map(r.value);
    if (r.vertical) {
      out += "<line x1=\"" + num(p) + "\" y1=\"" + num(kTop) + "\" x2=\"" + num(p) + "\" y2=\"" +
             num(kTop + ph) + "\"";
    } else {
      out += "<line x1=\"" + num(kLeft) + "\" y1=\"" + num(p) + "\" x2=\"" + num(kLeft + pw) +
             "\" y2=\"" + num(p) + "\"";
    }
    out += " stroke=\"#555\" stroke-width=\"1\" stroke-dasharray=\"3 3\" clip-path=\"url(#" + clip +
           ")\"/>\n";
    if (!r.label.empty()) {
      const double tx = r.vertical ? p + 3 : kLeft + 4;
      const double ty = r.vertical ? kTop + ph - 6 : p - 3;
      out += "<text x=\"" + num(tx) + "\" y=\"" + num(ty) + "\" font-size=\"10\" fill=\"#444\">" +
             xml_escape(r.label) + "</text>\n";
    }
  }
  for (const Series& s : chart.series) {
    if (s.line) polyline(out, s.points, ax, ay, s.colour, s.width, s.dashed, clip);
    if (s.dots) {
      out += "<g fill=\"" + std::string(s.colour) + "\" clip-path=\"url(#" + clip + ")\">\n";
      for (const Point& p : s.points) {
        if ((chart.log_x && p.x <= 0.0) || (chart.log_y && p.y <= 0.0)) continue;
        out +=
            "<circle cx=\"" + num(ax.map(p.x)) + "\" cy=\"" + num(ay.map(p.y)) + "\" r=\"3\"/>\n";
      }
      out += "</g>\n";
    }
    if (s.markers && !s.points.empty()) {
      const Point a = s.points.front(), b = s.points.back();
      out += "<circle cx=\"" + num(ax.map(a.x)) + "\" cy=\"" + num(ay.map(a.y)) +
             "\" r=\"4\" fill=\"none\" stroke=\"" + s.colour + "\" stroke-width=\"1.5\"/>\n";
      out += "<rect x=\"" + num(ax.map(b.x) - 3.5) + "\" y=\"" + num(ay.map(b.y) - 3.5) +
             "\" width=\"7\" height=\"7\" fill=\"" + s.colour + "\"/>\n";
    }
  }
  out += "<rect x=\"" + num(kLeft) + "\" y=\"" + num(kTop) + "\" width=\"" + num(pw) +
         "\" height=\"" + num(ph) + "\" fill=\"none\" stroke=\"#444\" stroke-width=\"1\"/>\n";

  // Legend in the top-right corner of the plot area.
  double legend_w = 0.0;
  std::size_t entries = 0;
  for (const Series& s : chart.series) {
    if (s.name.empty()) continue;
    legend_w = std::max(legend_w, text_width(s.name, 11));
    ++entries;
  }
  if (entries > 0) {
    const double w = legend_w + 38, h = 16.0 * static_cast<double>(entries) + 6;
    const double lx = kLeft + pw - w - 6, ly = kTop + 6;
    out += "<g font-size=\"11\" fill=\"#222\"><rect x=\"" + num(lx) + "\" y=\"" + num(ly) +
           "\" width=\"" + num(w) + "\" height=\"" + num(h) +
           "\" fill=\"#ffffff\" fill-opacity=\"0.85\" stroke=\"#bbb\"/>\n";
    double ey = ly + 14;
    for (const Series& s : chart.series) {
      if (s.name.empty()) continue;
      out += "<line x1=\"" + num(lx + 6) + "\" y1=\"" + num(ey - 4) + "\" x2=\"" + num(lx + 28) +
             "\" y2=\"" + num(ey - 4) + "\" stroke=\"" + s.colour + "\" stroke-width=\"2\"" +
             (s.dashed ? " stroke-dasharray=\"6 4\"" : "") + "/>\n";
      out += "<text x=\"" + num(lx + 33) + "\" y=\"" + num(ey) + "\">" + xml_escape(s.name) +
             "</text>\n";
      ey += 16;
    }
    out += "</g>\n";
  }
  out += "</g>\n";
  return out;
}

}  // namespace smcsim::plots
