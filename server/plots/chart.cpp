#include "plots/chart.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>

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

}  // namespace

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

namespace {

constexpr double kTickFont = 11, kAxisFont = 12, kRefFont = 10, kLegendFont = 11, kLegendRow = 16;
// px from the bottom of the plot area to the top of the x tick labels: the lowest y tick label
// reaches half its size below the plot area.
constexpr double kXTickGap = 6;

struct Axis {
  double lo, hi;  // data range shown
  double p0, p1;  // pixel positions of lo and hi
  bool log = false;
  [[nodiscard]] double map(double v) const { return p0 + axis_position(v, lo, hi, log, p1 - p0); }
};

struct Box {
  double x0, y0, x1, y1;
  [[nodiscard]] bool intersects(const Box& o) const {
    return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1;
  }
};

// Room taken from the plot area for what found no free place inside it.
struct Reserve {
  double bottom = 0.0;  // legend rows below the x axis title
  double right = 0.0;   // labels of horizontal reference lines
};

// Where everything of one chart goes, in the chart's own pixels.
struct Frame {
  double w = 0, h = 0;
  double left = 0, right = 0, top = 0, bottom = 0;
  double pw = 0, ph = 0;
  double title_font = 14, title_y = 19;
  Axis ax{0, 1, 0, 1}, ay{0, 1, 0, 1};
  AxisTicks xt, yt;
  [[nodiscard]] Box plot() const { return {left, top, left + pw, top + ph}; }
};

// The centre of a text `w` wide near `c` that keeps it within [0, size] when it can.
double centred(double c, double w, double size) {
  return std::max(std::min(c, size - 3.0 - w / 2), std::min(3.0 + w / 2, size / 2));
}

double fitted_font(const std::string& text, double font, double room) {
  const double w = text_width(text, font);
  return w > room && w > 0.0 ? std::max(7.0, std::floor(font * room / w)) : font;
}

// Pads [lo, hi] by `fraction` of the result on each side (in log10 on a log axis).
Range padded(Range r, double fraction, bool log) {
  fraction = std::clamp(fraction, 0.0, 0.3);
  if (log) {
    const Range l = padded({std::log10(r.lo), std::log10(r.hi)}, fraction, false);
    return {std::pow(10.0, l.lo), std::pow(10.0, l.hi)};
  }
  const double grown = (r.hi - r.lo) / (1.0 - 2.0 * fraction);
  return {r.lo - fraction * grown, r.hi + fraction * grown};
}

// Categorical ticks: every k-th category labelled, each label cut to its slot.
AxisTicks category_ticks(const std::vector<std::string>& names, double length, double before,
                         double after) {
  AxisTicks t;
  const auto n = static_cast<double>(names.size());
  t.lo = -0.5;
  t.hi = n - 0.5;
  t.font = kTickFont;
  const double slot = length / n;
  std::size_t every = 1;
  const auto widest = [&](std::size_t k) {
    double w = 0.0;
    for (std::size_t i = 0; i < names.size(); i += k) w = std::max(w, text_width(names[i], t.font));
    return w;
  };
  while (every < names.size() && widest(every) > slot * static_cast<double>(every) - 6.0 &&
         slot * static_cast<double>(every) < 120.0) {
    ++every;
  }
  const double room = std::max(12.0, slot * static_cast<double>(every) - 6.0);
  for (std::size_t i = 0; i < names.size(); i += every) {
    // Cut to the slot, and to what the ends of the axis leave.
    const double centre = (static_cast<double>(i) + 0.5) * slot;
    const double limit = std::min(room, 2.0 * std::min(centre + before, length + after - centre));
    const std::string label = shortened(names[i], limit, t.font);
    t.values.push_back(static_cast<double>(i));
    t.labels.push_back(label);
  }
  return t;
}

Frame layout(const Chart& c, double w, double h, const Reserve& reserve) {
  Frame f;
  f.w = w;
  f.h = h;
  const bool small = h < 150.0;
  f.title_font = fitted_font(c.title, small ? 12.0 : 14.0, w - 8.0);
  f.top = c.title.empty() ? 10.0 : (small ? 26.0 : 30.0);
  f.title_y = f.top - (small ? 10.0 : 11.0);
  f.bottom = kXTickGap + kTickFont + 2.0 + (c.x_label.empty() ? 0.0 : 4.0 + kAxisFont) + 4.0 +
             reserve.bottom;
  const double left_fixed = c.y_label.empty() ? 4.0 : 6.0 + kAxisFont + 2.0;
  f.right = 14.0 + reserve.right;
  f.ph = std::max(20.0, h - f.top - f.bottom);

  const bool categorical = !c.x_categories.empty();
  Range rx, ry;
  bool h_refs = false;
  for (const Series& s : c.series) {
    if (!s.fit) continue;
    for (const Point& p : s.points) {
      if (!c.log_x || p.x > 0.0) rx.add(p.x);
      if (!c.log_y || p.y > 0.0) ry.add(p.y);
    }
  }
  for (const RefLine& r : c.ref_lines) {
    if (r.vertical) {
      if (!categorical && (!c.log_x || r.value > 0.0)) rx.add(r.value);
    } else if (!c.log_y || r.value > 0.0) {
      ry.add(r.value);
      h_refs = true;
    }
  }
  rx = drawable(rx, c.log_x);
  ry = drawable(ry, c.log_y);
  // Headroom: no data and no reference line on the frame, and room for a reference line's
  // label between it and the frame.
  const auto y_range = [&] {
    return padded(ry, std::max(0.04, (h_refs ? kRefFont + 6.0 : 4.0) / f.ph), c.log_y);
  };
  const auto x_range = [&](double pw) {
    if (categorical) return Range{-0.5, static_cast<double>(c.x_categories.size()) - 0.5};
    if (!c.tight_x || c.log_x) return padded(rx, std::max(0.04, 4.0 / pw), c.log_x);
    // A time axis spans the data, unless a vertical line would sit on its ends.
    const double margin = 0.02 * (rx.hi - rx.lo);
    for (const RefLine& r : c.ref_lines) {
      if (r.vertical && (r.value < rx.lo + margin || r.value > rx.hi - margin)) {
        return padded(rx, 0.02, false);
      }
    }
    return rx;
  };
  const int min_y = h < 150.0 ? 3 : 4, min_x = w < 150.0 ? 3 : 4;
  f.left = left_fixed + 30.0;
  for (int pass = 0; pass < 3; ++pass) {
    f.pw = std::max(20.0, w - f.left - f.right);
    Range x = x_range(f.pw), y = y_range();
    if (c.equal_aspect) {
      const double units = std::max((x.hi - x.lo) / f.pw, (y.hi - y.lo) / f.ph) * 1.06;
      const double cx = 0.5 * (x.lo + x.hi), cy = 0.5 * (y.lo + y.hi);
      x = {cx - 0.5 * units * f.pw, cx + 0.5 * units * f.pw};
      y = {cy - 0.5 * units * f.ph, cy + 0.5 * units * f.ph};
    }
    f.yt = axis_ticks({.lo = y.lo,
                       .hi = y.hi,
                       .length = f.ph,
                       .horizontal = false,
                       .log = c.log_y,
                       .extend = !c.equal_aspect,
                       .min_ticks = min_y,
                       .font = kTickFont,
                       .before = kXTickGap,
                       .after = c.title.empty() ? f.top - 2.0 : f.top - f.title_y - 5.0,
                       // Long y labels would leave a narrow panel no room for its x axis.
                       .max_label = std::max(40.0, 0.2 * w)});
    double label_w = 0.0;
    for (const std::string& l : f.yt.labels) label_w = std::max(label_w, text_width(l, f.yt.font));
    const double left = left_fixed + label_w + 6.0;
    const double pw = std::max(20.0, w - left - f.right);
    const double before = left - left_fixed - 2.0, after = f.right - reserve.right - 2.0;
    if (categorical) {
      f.xt = category_ticks(c.x_categories, pw, before, after);
    } else {
      const Range xr = c.equal_aspect ? x : x_range(pw);
      f.xt = axis_ticks({.lo = xr.lo,
                         .hi = xr.hi,
                         .length = pw,
                         .horizontal = true,
                         .log = c.log_x,
                         .extend = !c.tight_x && !c.log_x && !c.equal_aspect,
                         .min_ticks = min_x,
                         .font = kTickFont,
                         .before = before,
                         .after = after});
    }
    const bool settled = left == f.left;
    f.left = left;
    f.pw = pw;
    if (settled || !c.equal_aspect) break;
  }
  f.ax = {f.xt.lo, f.xt.hi, f.left, f.left + f.pw, f.xt.log};
  f.ay = {f.yt.lo, f.yt.hi, f.top + f.ph, f.top, f.yt.log};
  return f;
}

// Which cells of the plot area something is drawn in (3 px cells).
class Occupancy {
 public:
  explicit Occupancy(const Box& area)
      : area_(area),
        nx_(static_cast<std::size_t>(std::ceil((area.x1 - area.x0) / kCell)) + 1),
        ny_(static_cast<std::size_t>(std::ceil((area.y1 - area.y0) / kCell)) + 1),
        cells_(nx_ * ny_, 0) {}

  void mark(double x, double y) {
    if (!(x >= area_.x0 && x <= area_.x1 && y >= area_.y0 && y <= area_.y1)) return;
    cells_[cell_y(y) * nx_ + cell_x(x)] = 1;
  }
  // Every cell the segment passes, a step of at most one cell at a time (a chattering torque
  // draws thousands of segments across the plot: this is the hot loop of a render).
  void segment(Point a, Point b) {
    if (!clip(a, b)) return;
    const double ax = (a.x - area_.x0) / kCell, ay = (a.y - area_.y0) / kCell;
    const double bx = (b.x - area_.x0) / kCell, by = (b.y - area_.y0) / kCell;
    const double steps = std::ceil(std::max(std::abs(bx - ax), std::abs(by - ay)));
    const double dx = steps > 0 ? (bx - ax) / steps : 0.0, dy = steps > 0 ? (by - ay) / steps : 0.0;
    const auto last_x = static_cast<double>(nx_ - 1), last_y = static_cast<double>(ny_ - 1);
    double x = ax, y = ay;
    for (double k = 0; k <= steps; k += 1.0, x += dx, y += dy) {
      const auto i = static_cast<std::size_t>(std::clamp(x, 0.0, last_x));
      const auto j = static_cast<std::size_t>(std::clamp(y, 0.0, last_y));
      cells_[j * nx_ + i] = 1;
    }
  }
  // Marked cells under the box (its edges by half a pixel inside: a label 3 px off a line does
  // not share the line's cell).
  [[nodiscard]] int count(const Box& b) const {
    if (!(b.x1 > area_.x0 && b.x0 < area_.x1 && b.y1 > area_.y0 && b.y0 < area_.y1)) return 0;
    int n = 0;
    const std::size_t x0 = cell_x(b.x0 + 0.5), x1 = cell_x(b.x1 - 0.5), y0 = cell_y(b.y0 + 0.5),
                      y1 = cell_y(b.y1 - 0.5);
    for (std::size_t j = y0; j <= y1; ++j) {
      for (std::size_t i = x0; i <= x1; ++i) n += cells_[j * nx_ + i];
    }
    return n;
  }

 private:
  static constexpr double kCell = 3.0;
  [[nodiscard]] std::size_t cell_x(double x) const {
    return static_cast<std::size_t>(
        std::clamp(std::floor((x - area_.x0) / kCell), 0.0, static_cast<double>(nx_ - 1)));
  }
  [[nodiscard]] std::size_t cell_y(double y) const {
    return static_cast<std::size_t>(
        std::clamp(std::floor((y - area_.y0) / kCell), 0.0, static_cast<double>(ny_ - 1)));
  }
  // Liang-Barsky: the part of a-b inside the area.
  bool clip(Point& a, Point& b) const {
    double t0 = 0.0, t1 = 1.0;
    const double dx = b.x - a.x, dy = b.y - a.y;
    const double p[4] = {-dx, dx, -dy, dy};
    const double q[4] = {a.x - area_.x0, area_.x1 - a.x, a.y - area_.y0, area_.y1 - a.y};
    for (int i = 0; i < 4; ++i) {
      if (p[i] == 0.0) {
        if (q[i] < 0.0) return false;
        continue;
      }
      const double t = q[i] / p[i];
      if (p[i] < 0.0) {
        t0 = std::max(t0, t);
      } else {
        t1 = std::min(t1, t);
      }
      if (t0 > t1) return false;
    }
    const Point a0 = a;
    a = {a0.x + t0 * dx, a0.y + t0 * dy};
    b = {a0.x + t1 * dx, a0.y + t1 * dy};
    return true;
  }
  Box area_;
  std::size_t nx_, ny_;
  std::vector<unsigned char> cells_;
};

bool drawable_point(const Chart& c, const Point& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && (!c.log_x || p.x > 0.0) &&
         (!c.log_y || p.y > 0.0);
}

Occupancy occupancy(const Chart& c, const Frame& f) {
  Occupancy occ(f.plot());
  const auto add = [&](const Series& s, bool line) {
    const Point* last = nullptr;
    for (const Point& p : s.points) {
      if (!drawable_point(c, p)) {
        last = nullptr;
        continue;
      }
      const Point q{f.ax.map(p.x), f.ay.map(p.y)};
      if (line && last) occ.segment({f.ax.map(last->x), f.ay.map(last->y)}, q);
      if (s.dots || s.markers || !line) {
        for (const double d : {-4.0, 0.0, 4.0}) {
          occ.mark(q.x + d, q.y);
          occ.mark(q.x, q.y + d);
        }
      }
      occ.mark(q.x, q.y);
      last = &p;
    }
  };
  for (const Series& s : c.background) add(s, true);
  for (const Series& s : c.series) add(s, s.line);
  return occ;
}

// Where a label or the legend went.
enum class Where {
  kNowhere,      // no label, or no room at all
  kInside,       // on a free spot of the plot area
  kOverlapping,  // the least covered spot of the plot area (no margin to go to)
  kMargin,       // right of the plot area (a horizontal line's label), below it (the legend)
  kLegend,       // a vertical line's label: an entry of the legend
};

struct Placed {
  Box box{0, 0, 0, 0};
  Where where = Where::kNowhere;
  int score = std::numeric_limits<int>::max();
  double font = kRefFont;
};

struct RefGeometry {
  bool vertical;
  double at;  // px: x of a vertical line, y of a horizontal one
};

std::vector<RefGeometry> ref_geometry(const Chart& c, const Frame& f) {
  std::vector<RefGeometry> out;
  for (const RefLine& r : c.ref_lines) {
    const bool shown = r.vertical ? (!c.log_x || r.value > 0.0) && c.x_categories.empty()
                                  : (!c.log_y || r.value > 0.0);
    out.push_back({r.vertical, shown ? (r.vertical ? f.ax.map(r.value) : f.ay.map(r.value))
                                     : std::numeric_limits<double>::quiet_NaN()});
  }
  return out;
}

// More than the data cells any label covers.
constexpr int kOverLabel = 1'000'000;

// Data under the box, reference lines through it, boxes already placed on it.
int score(const Box& placed, const Occupancy& occ, const std::vector<RefGeometry>& refs,
          std::size_t own, const std::vector<Box>& taken) {
  // With a pixel and a half to spare around it: text widths are estimates.
  const Box b{placed.x0 - 1.5, placed.y0 - 1.0, placed.x1 + 1.5, placed.y1 + 1.0};
  int n = occ.count(b);
  for (std::size_t i = 0; i < refs.size(); ++i) {
    if (i == own || std::isnan(refs[i].at)) continue;
    const bool crosses = refs[i].vertical ? refs[i].at > b.x0 - 1 && refs[i].at < b.x1 + 1
                                          : refs[i].at > b.y0 - 1 && refs[i].at < b.y1 + 1;
    n += crosses ? 50 : 0;
  }
  for (const Box& t : taken) n += b.intersects(t) ? kOverLabel : 0;
  return n;
}

Placed best_of(const std::vector<Box>& candidates, const Box& area, const Occupancy& occ,
               const std::vector<RefGeometry>& refs, std::size_t own,
               const std::vector<Box>& taken) {
  Placed best;
  for (const Box& b : candidates) {
    if (b.x0 < area.x0 + 1 || b.x1 > area.x1 - 1 || b.y0 < area.y0 + 1 || b.y1 > area.y1 - 1) {
      continue;
    }
    const int s = score(b, occ, refs, own, taken);
    if (s < best.score) best = {b, s == 0 ? Where::kInside : Where::kOverlapping, s};
  }
  return best;
}

struct LegendEntry {
  std::string name;
  std::string colour;
  bool dashed;
};

// The named series, but not one alone that the title or the y axis already names ("tau1" of
// "tau1 (N·m)"), and the labels of vertical lines that found no place by their line.
std::vector<LegendEntry> legend_entries(const Chart& c, const std::vector<Placed>& ref_labels) {
  std::vector<LegendEntry> out;
  for (const Series& s : c.series) {
    if (!s.name.empty()) out.push_back({s.name, s.colour, s.dashed});
  }
  if (out.size() == 1 && (c.y_label.find(out[0].name) != std::string::npos ||
                          c.title.find(out[0].name) != std::string::npos)) {
    out.clear();
  }
  for (std::size_t i = 0; i < c.ref_lines.size(); ++i) {
    const RefLine& r = c.ref_lines[i];
    if (ref_labels[i].where == Where::kLegend) {
      out.push_back({r.label, "#555555", true});
    }
  }
  return out;
}

double entry_width(const LegendEntry& e) {
  return 33.0 + text_width(e.name, kLegendFont) + 10.0;
}

// Rows of a legend laid out below the plot within `room` px.
int legend_rows(const std::vector<LegendEntry>& entries, double room) {
  int rows = entries.empty() ? 0 : 1;
  double x = 0.0;
  for (const LegendEntry& e : entries) {
    if (x > 0.0 && x + entry_width(e) > room) {
      ++rows;
      x = 0.0;
    }
    x += entry_width(e);
  }
  return rows;
}

// Where the reference labels and the legend go.
struct Placement {
  std::vector<Placed> refs;  // per reference line (empty box: no label)
  std::vector<LegendEntry> legend;
  Placed legend_box;
  bool legend_below = false;
};

Placement place(const Chart& c, const Frame& f, const Reserve& reserve) {
  const Occupancy occ = occupancy(c, f);
  const std::vector<RefGeometry> geometry = ref_geometry(c, f);
  const Box area = f.plot();
  Placement out;
  std::vector<Box> taken;
  out.refs.resize(c.ref_lines.size());
  for (std::size_t i = 0; i < c.ref_lines.size(); ++i) {
    const RefLine& r = c.ref_lines[i];
    if (r.label.empty() || std::isnan(geometry[i].at)) continue;
    const double p = geometry[i].at;
    // Along the line, on either side of it: the ends first, then seven places between them;
    // at 10 px, else smaller.
    Placed best;
    for (const double font : {kRefFont, kRefFont - 1.0, kRefFont - 2.0}) {
      const double w = text_width(r.label, font) + 2.0, h = font + 2.0;
      std::vector<Box> candidates;
      const double room = r.vertical ? area.y1 - area.y0 - h - 6.0 : area.x1 - area.x0 - w - 8.0;
      for (const double k : {0.0, 8.0, 4.0, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0}) {
        const double along = std::max(0.0, room) * k / 8.0;
        if (r.vertical) {
          const double y0 = area.y0 + 3.0 + along;
          candidates.push_back({p + 3.0, y0, p + 3.0 + w, y0 + h});
          candidates.push_back({p - 3.0 - w, y0, p - 3.0, y0 + h});
        } else {
          const double x0 = area.x0 + 4.0 + along;
          candidates.push_back({x0, p - 3.0 - h, x0 + w, p - 3.0});
          candidates.push_back({x0, p + 3.0, x0 + w, p + 3.0 + h});
        }
      }
      Placed at = best_of(candidates, area, occ, geometry, i, taken);
      at.font = font;
      if (font == kRefFont || at.score < best.score) best = at;
      if (best.where == Where::kInside) break;
    }
    const double w = text_width(r.label, kRefFont) + 2.0, h = kRefFont + 2.0;  // in the margin
    // Never over the data or another label: rather in the margin or the legend, or not at all
    // (a panel too small for it still has its ticks).
    if (best.where == Where::kOverlapping) best.where = Where::kNowhere;
    if (best.where != Where::kInside) {
      if (r.vertical) {
        best.where = Where::kLegend;
      } else if (reserve.right > 0.0) {
        best = {{area.x1 + 4.0, p - 0.5 * h, area.x1 + 4.0 + w, p + 0.5 * h}, Where::kMargin, 0};
      } else if (best.where == Where::kNowhere) {
        best.box = {0.0, 0.0, w, h};  // its size, for the margin the next layout may give
      }
    }
    if (best.where != Where::kLegend && best.where != Where::kNowhere) taken.push_back(best.box);
    out.refs[i] = best;
  }
  // Labels in the right margin are pushed apart from each other.
  std::vector<std::size_t> outside;
  for (std::size_t i = 0; i < out.refs.size(); ++i) {
    if (out.refs[i].where == Where::kMargin) {
      outside.push_back(i);
    }
  }
  std::sort(outside.begin(), outside.end(),
            [&](std::size_t a, std::size_t b) { return out.refs[a].box.y0 < out.refs[b].box.y0; });
  for (std::size_t k = 1; k < outside.size(); ++k) {
    Box& prev = out.refs[outside[k - 1]].box;
    Box& b = out.refs[outside[k]].box;
    if (b.y0 < prev.y1 + 1.0) {
      const double d = prev.y1 + 1.0 - b.y0;
      b.y0 += d;
      b.y1 += d;
    }
  }

  out.legend = legend_entries(c, out.refs);
  if (out.legend.empty()) return out;
  double lw = 0.0;
  for (const LegendEntry& e : out.legend) lw = std::max(lw, text_width(e.name, kLegendFont));
  const double w = lw + 38.0, h = kLegendRow * static_cast<double>(out.legend.size()) + 6.0;
  // The corners first (top right, top left, bottom right, bottom left), then the middles of
  // the edges, then anywhere on a 5 x 5 grid.
  std::vector<Box> candidates;
  const double fx[5] = {1.0, 0.0, 0.5, 0.25, 0.75}, fy[5] = {0.0, 1.0, 0.5, 0.25, 0.75};
  for (const double y : fy) {
    for (const double x : fx) {
      const double x0 = area.x0 + 6.0 + x * (area.x1 - area.x0 - 12.0 - w);
      const double y0 = area.y0 + 6.0 + y * (area.y1 - area.y0 - 12.0 - h);
      candidates.push_back({x0, y0, x0 + w, y0 + h});
    }
  }
  out.legend_box = best_of(candidates, area, occ, geometry, geometry.size(), taken);
  if (out.legend_box.where != Where::kInside && reserve.bottom > 0.0) {
    out.legend_below = true;
    const double top = f.top + f.ph + f.bottom - reserve.bottom;
    out.legend_box = {{4.0, top, f.w - 4.0, top + reserve.bottom - 2.0}, Where::kMargin, 0};
  } else if (out.legend_box.where == Where::kNowhere) {
    out.legend_box.box = {area.x0, area.y0, area.x0 + w, area.y0 + h};  // no room: drawn over
  }
  // The legend goes before any reference label it would cover.
  for (std::size_t i = 0; i < out.refs.size(); ++i) {
    Placed& r = out.refs[i];
    if (r.where != Where::kNowhere && r.where != Where::kLegend &&
        r.box.intersects(out.legend_box.box) && !out.legend_below) {
      r.where = Where::kNowhere;
    }
  }
  return out;
}

void polyline(std::string& out, const Chart& c, const std::vector<Point>& pts, const Frame& f,
              const char* colour, double width, bool dashed, double opacity,
              const std::string& clip) {
  if (pts.empty()) return;
  out += "<polyline fill=\"none\" stroke=\"";
  out += colour;
  out += "\" stroke-width=\"" + num(width) + "\" stroke-linejoin=\"round\"";
  if (dashed) out += " stroke-dasharray=\"6 4\"";
  if (opacity < 1.0) out += " stroke-opacity=\"" + num(opacity) + "\"";
  out += " clip-path=\"url(#" + clip + ")\" points=\"";
  double last_x = kInf, last_y = kInf;
  for (const Point& p : pts) {
    if (!drawable_point(c, p)) continue;
    const double px = std::round(f.ax.map(p.x) * 10.0) / 10.0;
    const double py = std::round(f.ay.map(p.y) * 10.0) / 10.0;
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

// A series that turns back about every pixel column (a chattering torque) hides whatever it
// is drawn over.
bool is_dense(const Series& s, const Frame& f) {
  if (!s.line || s.points.size() < 3) return false;
  std::size_t turns = 0;
  for (std::size_t i = 2; i < s.points.size(); ++i) {
    const double a = s.points[i - 1].y - s.points[i - 2].y, b = s.points[i].y - s.points[i - 1].y;
    turns += (a > 0.0 && b < 0.0) || (a < 0.0 && b > 0.0) ? 1 : 0;
  }
  return static_cast<double>(turns) > 0.5 * f.pw;
}

double envelope(const Series& s) {
  Range r;
  for (const Point& p : s.points) r.add(p.y);
  return r.empty() ? 0.0 : r.hi - r.lo;
}

}  // namespace

std::string render_chart(const Chart& chart, double x, double y, double width, double height) {
  Reserve reserve;
  Frame f = layout(chart, width, height, reserve);
  Placement placement = place(chart, f, reserve);
  // What found no free place inside the plot area goes to the margins: one more layout.
  {
    Reserve wanted;
    for (std::size_t i = 0; i < placement.refs.size(); ++i) {
      const Placed& p = placement.refs[i];
      if (!chart.ref_lines[i].vertical && !chart.ref_lines[i].label.empty() &&
          p.where != Where::kInside) {
        wanted.right = std::max(wanted.right, p.box.x1 - p.box.x0 + 6.0);
      }
    }
    if (!placement.legend.empty() && placement.legend_box.where != Where::kInside) {
      wanted.bottom =
          kLegendRow * static_cast<double>(legend_rows(placement.legend, width - 8.0)) + 4.0;
    }
    // Only while the plot area keeps a usable size.
    if (f.ph - wanted.bottom < std::max(40.0, 0.3 * height)) wanted.bottom = 0.0;
    if (f.pw - wanted.right < std::max(120.0, 0.5 * width)) wanted.right = 0.0;
    if (wanted.bottom > 0.0 || wanted.right > 0.0) {
      reserve = wanted;
      f = layout(chart, width, height, reserve);
      placement = place(chart, f, reserve);
    }
  }
  const std::string clip =
      "clip" + std::to_string(static_cast<long>(x)) + "_" + std::to_string(static_cast<long>(y));
  const Box area = f.plot();

  std::string out;
  out.reserve(64 * 1024);
  out += "<g class=\"chart\" data-size=\"" + num(width) + " " + num(height) +
         "\" transform=\"translate(" + num(x) + "," + num(y) + ")\">\n";
  out += "<defs><clipPath id=\"" + clip + "\"><rect x=\"" + num(area.x0) + "\" y=\"" +
         num(area.y0) + "\" width=\"" + num(f.pw) + "\" height=\"" + num(f.ph) +
         "\"/></clipPath></defs>\n";
  if (!chart.title.empty()) {
    out += "<text x=\"" +
           num(centred(f.left + f.pw / 2, text_width(chart.title, f.title_font), width)) +
           "\" y=\"" + num(f.title_y) + "\" text-anchor=\"middle\" font-size=\"" +
           num(f.title_font) + "\" font-weight=\"bold\" fill=\"#222\">" + xml_escape(chart.title) +
           "</text>\n";
  }

  // Grid and tick labels.
  out += "<g stroke=\"#e3e3e3\" stroke-width=\"1\">\n";
  for (const double t : f.xt.values) {
    const double px = f.ax.map(t);
    out += "<line x1=\"" + num(px) + "\" y1=\"" + num(area.y0) + "\" x2=\"" + num(px) + "\" y2=\"" +
           num(area.y1) + "\"/>\n";
  }
  for (const double t : f.yt.values) {
    const double py = f.ay.map(t);
    out += "<line x1=\"" + num(area.x0) + "\" y1=\"" + num(py) + "\" x2=\"" + num(area.x1) +
           "\" y2=\"" + num(py) + "\"/>\n";
  }
  out += std::string("</g>\n<g class=\"xticks") +
         (chart.x_categories.empty() ? "" : " categorical") + "\" font-size=\"" + num(f.xt.font) +
         "\" fill=\"#333\" text-anchor=\"middle\">\n";
  for (std::size_t i = 0; i < f.xt.values.size(); ++i) {
    out += "<text x=\"" + num(f.ax.map(f.xt.values[i])) + "\" y=\"" +
           num(area.y1 + kXTickGap + 0.8 * f.xt.font) + "\">" + xml_escape(f.xt.labels[i]) +
           "</text>\n";
  }
  out += "</g>\n<g class=\"yticks\" font-size=\"" + num(f.yt.font) +
         "\" fill=\"#333\" text-anchor=\"end\">\n";
  for (std::size_t i = 0; i < f.yt.values.size(); ++i) {
    out += "<text x=\"" + num(area.x0 - 5.0) + "\" y=\"" +
           num(f.ay.map(f.yt.values[i]) + 0.35 * f.yt.font) + "\">" + xml_escape(f.yt.labels[i]) +
           "</text>\n";
  }
  out += "</g>\n";
  const std::string x_title = chart.x_label + f.xt.note;
  if (!x_title.empty()) {
    const double font = fitted_font(x_title, kAxisFont, width - 8.0);
    out += "<text x=\"" + num(centred(f.left + f.pw / 2, text_width(x_title, font), width)) +
           "\" y=\"" + num(area.y1 + kXTickGap + kTickFont + 2.0 + 4.0 + 0.8 * kAxisFont) +
           "\" text-anchor=\"middle\" font-size=\"" + num(font) + "\" fill=\"#222\">" +
           xml_escape(x_title) + "</text>\n";
  }
  const std::string y_title = chart.y_label + f.yt.note;
  if (!y_title.empty()) {
    const double font = fitted_font(y_title, kAxisFont, height - 8.0);
    const double centre = centred(f.top + f.ph / 2, text_width(y_title, font), height);
    out += "<text transform=\"translate(" + num(6.0 + 0.8 * font) + "," + num(centre) +
           ") rotate(-90)\" text-anchor=\"middle\" font-size=\"" + num(font) + "\" fill=\"#222\">" +
           xml_escape(y_title) + "</text>\n";
  }

  for (const Series& s : chart.background) {
    polyline(out, chart, s.points, f, "#9a9a9a", s.width, s.dashed, 1.0, clip);
  }
  const std::vector<RefGeometry> geometry = ref_geometry(chart, f);
  for (std::size_t i = 0; i < chart.ref_lines.size(); ++i) {
    const double p = geometry[i].at;
    if (std::isnan(p)) continue;
    if (geometry[i].vertical) {
      out += "<line class=\"ref\" x1=\"" + num(p) + "\" y1=\"" + num(area.y0) + "\" x2=\"" +
             num(p) + "\" y2=\"" + num(area.y1) + "\"";
    } else {
      out += "<line class=\"ref\" x1=\"" + num(area.x0) + "\" y1=\"" + num(p) + "\" x2=\"" +
             num(area.x1) + "\" y2=\"" + num(p) + "\"";
    }
    out += " stroke=\"#555\" stroke-width=\"1\" stroke-dasharray=\"3 3\"/>\n";
  }
  // Dense series first, the widest band at the back and translucent, so that a series drawn
  // over it still shows; then the others in their order.
  std::vector<std::size_t> order;
  std::vector<bool> dense(chart.series.size(), false);
  for (std::size_t i = 0; i < chart.series.size(); ++i) {
    dense[i] = is_dense(chart.series[i], f);
    if (dense[i]) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return envelope(chart.series[a]) > envelope(chart.series[b]);
  });
  const bool several_dense = order.size() > 1 || (order.size() == 1 && chart.series.size() > 1);
  for (std::size_t i = 0; i < chart.series.size(); ++i) {
    if (!dense[i]) order.push_back(i);
  }
  for (const std::size_t i : order) {
    const Series& s = chart.series[i];
    if (s.line) {
      polyline(out, chart, s.points, f, s.colour, s.width, s.dashed,
               dense[i] && several_dense ? 0.6 : 1.0, clip);
    }
    if (s.dots) {
      out += "<g fill=\"" + std::string(s.colour) + "\" clip-path=\"url(#" + clip + ")\">\n";
      for (const Point& p : s.points) {
        if (!drawable_point(chart, p)) continue;
        out += "<circle cx=\"" + num(f.ax.map(p.x)) + "\" cy=\"" + num(f.ay.map(p.y)) +
               "\" r=\"3\"/>\n";
      }
      out += "</g>\n";
    }
    if (s.markers && !s.points.empty() && drawable_point(chart, s.points.front()) &&
        drawable_point(chart, s.points.back())) {
      const Point a = s.points.front(), b = s.points.back();
      out += "<circle cx=\"" + num(f.ax.map(a.x)) + "\" cy=\"" + num(f.ay.map(a.y)) +
             "\" r=\"4\" fill=\"none\" stroke=\"" + s.colour + "\" stroke-width=\"1.5\"/>\n";
      out += "<rect x=\"" + num(f.ax.map(b.x) - 3.5) + "\" y=\"" + num(f.ay.map(b.y) - 3.5) +
             "\" width=\"7\" height=\"7\" fill=\"" + s.colour + "\"/>\n";
    }
  }
  out += "<rect x=\"" + num(area.x0) + "\" y=\"" + num(area.y0) + "\" width=\"" + num(f.pw) +
         "\" height=\"" + num(f.ph) + "\" fill=\"none\" stroke=\"#444\" stroke-width=\"1\"/>\n";

  for (std::size_t i = 0; i < chart.ref_lines.size(); ++i) {
    const Placed& p = placement.refs[i];
    if (p.where == Where::kNowhere || p.where == Where::kLegend) continue;
    out += "<text class=\"ref-label\" x=\"" + num(p.box.x0 + 1.0) + "\" y=\"" +
           num(p.box.y1 - 1.0 - 0.2 * p.font) + "\" font-size=\"" + num(p.font) +
           "\" fill=\"#444\">" + xml_escape(chart.ref_lines[i].label) + "</text>\n";
  }

  if (!placement.legend.empty()) {
    const Box& b = placement.legend_box.box;
    out += "<g class=\"legend\" font-size=\"" + num(kLegendFont) + "\" fill=\"#222\">";
    if (!placement.legend_below) {
      out += "<rect x=\"" + num(b.x0) + "\" y=\"" + num(b.y0) + "\" width=\"" + num(b.x1 - b.x0) +
             "\" height=\"" + num(b.y1 - b.y0) +
             "\" fill=\"#ffffff\" fill-opacity=\"0.85\" stroke=\"#bbb\"/>";
    }
    out += "\n";
    double ex = b.x0, ey = b.y0 + 14.0;
    for (const LegendEntry& e : placement.legend) {
      if (placement.legend_below && ex > b.x0 && ex + entry_width(e) > b.x1) {
        ex = b.x0;
        ey += kLegendRow;
      }
      out += "<line x1=\"" + num(ex + 6) + "\" y1=\"" + num(ey - 4) + "\" x2=\"" + num(ex + 28) +
             "\" y2=\"" + num(ey - 4) + "\" stroke=\"" + e.colour + "\" stroke-width=\"2\"" +
             (e.dashed ? " stroke-dasharray=\"6 4\"" : "") + "/>\n";
      out += "<text x=\"" + num(ex + 33) + "\" y=\"" + num(ey) + "\">" + xml_escape(e.name) +
             "</text>\n";
      if (placement.legend_below) {
        ex += entry_width(e);
      } else {
        ey += kLegendRow;
      }
    }
    out += "</g>\n";
  }
  out += "</g>\n";
  return out;
}

}  // namespace smcsim::plots
