#pragma once
// Reads the charts of a plot back from its SVG text (the <g class="chart"> groups of
// server/plots/chart.cpp) and checks what a reader needs of them: enough labelled ticks per
// numeric axis, at round values, labels that do not overlap and are not clipped; reference
// labels and legends off the data and off each other, reference lines off the frame.
//
// Text extents are estimated here on their own, not with the server's estimate, and
// conservatively: DejaVu Sans and Verdana advance widths rounded up per character class (digits
// 0.636 em in both), ink from 0.76 em above the baseline (digit height 0.73 em) to 0.25 em below
// it (descenders of the legend's letters).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

namespace smcsim::testing {

struct Rect {
  double x0, y0, x1, y1;
  [[nodiscard]] bool overlaps(const Rect& o) const {
    return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1;
  }
};

inline double estimated_width(std::string_view text, double font) {
  double em = 0.0;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if ((c & 0xC0) == 0x80) continue;
    if (c >= '0' && c <= '9') {
      em += 0.64;
    } else if (c == '.' || c == ' ') {
      em += 0.37;
    } else if (c == '-') {
      em += 0.44;
    } else if (c == 'e') {
      em += 0.62;
    } else if (c == 'm' || c == 'w' || c == 'M' || c == 'W' || c == '%') {
      em += 1.1;
    } else if (c == 'f' || c == 'i' || c == 'j' || c == 'l' || c == 'r' || c == 't') {
      em += 0.5;  // 0.43 em at most
    } else if (c >= 'a' && c <= 'z') {
      em += 0.64;  // the widest other lowercase letters: 0.635 em
    } else {
      em += c >= 0x80 ? 1.0 : 0.85;
    }
  }
  return em * font;
}

struct SvgText {
  double x = 0, y = 0, font = 11;
  std::string anchor = "start";
  std::string text;
  [[nodiscard]] Rect ink() const {
    const double w = estimated_width(text, font);
    const double x0 = anchor == "middle" ? x - w / 2 : anchor == "end" ? x - w : x;
    return {x0, y - 0.76 * font, x0 + w, y + 0.25 * font};
  }
  // Tick labels are digits, '.', '-' and 'e': no descenders.
  [[nodiscard]] Rect digits() const {
    Rect r = ink();
    r.y1 = y + 0.02 * font;
    return r;
  }
};

struct Polyline {
  std::vector<std::pair<double, double>> points;
  bool ref = false;
};

struct ParsedChart {
  double x = 0, y = 0, w = 0, h = 0;  // the panel, document coordinates
  Rect plot{0, 0, 0, 0};              // the plot area, panel coordinates
  bool categorical_x = false;
  bool categorical_y = false;
  bool y_only = false;  // a lone vertical axis (a colour bar, an axis of parallel coordinates)
  std::vector<SvgText> x_ticks, y_ticks, ref_labels;
  std::vector<Rect> legends;           // panel coordinates
  std::vector<Polyline> traces;        // panel coordinates
  std::vector<double> h_refs, v_refs;  // reference lines, panel coordinates
};

inline double attr(const std::string& tag, const std::string& name, double fallback = 0.0) {
  const std::size_t at = tag.find(" " + name + "=\"");
  if (at == std::string::npos) return fallback;
  return std::strtod(tag.c_str() + at + name.size() + 3, nullptr);
}

inline std::string attr_text(const std::string& tag, const std::string& name) {
  const std::size_t at = tag.find(" " + name + "=\"");
  if (at == std::string::npos) return "";
  const std::size_t from = at + name.size() + 3;
  return tag.substr(from, tag.find('"', from) - from);
}

inline std::string unescape(std::string s) {
  for (const auto& [from, to] :
       {std::pair{"&lt;", "<"}, std::pair{"&gt;", ">"}, std::pair{"&quot;", "\""},
        std::pair{"&apos;", "'"}, std::pair{"&amp;", "&"}}) {
    for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at)) {
      s.replace(at, std::string_view(from).size(), to);
      at += std::string_view(to).size();
    }
  }
  return s;
}

// Each element `<name ...>` of `body`: its attributes, and the text up to `</name>` when
// `with_text`. A plain scan: std::regex recurses per character on long attributes.
inline std::vector<std::pair<std::string, std::string>> elements(const std::string& body,
                                                                 const std::string& name,
                                                                 bool with_text) {
  std::vector<std::pair<std::string, std::string>> out;
  const std::string open = "<" + name + " ", close = "</" + name + ">";
  for (std::size_t at = body.find(open); at != std::string::npos; at = body.find(open, at + 1)) {
    const std::size_t end = body.find('>', at);
    if (end == std::string::npos) break;
    std::string tag = body.substr(at + open.size() - 1, end - at - open.size() + 1);
    std::string text;
    if (with_text) {
      const std::size_t stop = body.find(close, end);
      text = body.substr(end + 1, stop == std::string::npos ? 0 : stop - end - 1);
    }
    out.emplace_back(std::move(tag), std::move(text));
  }
  return out;
}

// The <text> elements of `body` with the group's font size and anchor as defaults.
inline std::vector<SvgText> texts(const std::string& body, double font, const std::string& anchor) {
  std::vector<SvgText> out;
  for (const auto& [tag, text] : elements(body, "text", true)) {
    SvgText t;
    t.x = attr(tag, "x");
    t.y = attr(tag, "y");
    t.font = attr(tag, "font-size", font);
    t.anchor = attr_text(tag, "text-anchor");
    if (t.anchor.empty()) t.anchor = anchor;
    t.text = unescape(text);
    out.push_back(t);
  }
  return out;
}

// The content of the group that starts at `open` (the index of its "<g"), up to its "</g>".
inline std::string group_body(const std::string& svg, std::size_t open) {
  int depth = 0;
  std::size_t at = open;
  while (at < svg.size()) {
    const std::size_t next_open = svg.find("<g", at + 1), next_close = svg.find("</g>", at + 1);
    if (next_close == std::string::npos) return svg.substr(open);
    if (next_open != std::string::npos && next_open < next_close) {
      ++depth;
      at = next_open;
    } else {
      if (depth == 0) return svg.substr(open, next_close - open);
      --depth;
      at = next_close;
    }
  }
  return svg.substr(open);
}

inline std::vector<ParsedChart> parse_charts(const std::string& svg) {
  std::vector<ParsedChart> out;
  const std::string open = "<g class=\"chart\"";
  for (std::size_t at = svg.find(open); at != std::string::npos; at = svg.find(open, at + 1)) {
    ParsedChart c;
    const std::string tag = svg.substr(at, svg.find('>', at) - at);
    const std::string size = attr_text(tag, "data-size");
    c.w = std::strtod(size.c_str(), nullptr);
    c.h = std::strtod(size.c_str() + size.find(' '), nullptr);
    const std::string transform = attr_text(tag, "transform");
    c.x = std::strtod(transform.c_str() + transform.find('(') + 1, nullptr);
    c.y = std::strtod(transform.c_str() + transform.find(',') + 1, nullptr);
    c.y_only = attr_text(tag, "data-axes") == "y";
    const std::string body = group_body(svg, at);
    const std::size_t clip = body.find("<clipPath");
    if (clip != std::string::npos) {
      const std::string rect = body.substr(body.find("<rect", clip), 120);
      c.plot = {attr(rect, "x"), attr(rect, "y"), attr(rect, "x") + attr(rect, "width"),
                attr(rect, "y") + attr(rect, "height")};
    }
    for (const char* axis : {"xticks", "yticks"}) {
      const std::size_t a = body.find(std::string("<g class=\"") + axis);
      if (a == std::string::npos) continue;
      const std::string group = group_body(body, a);
      const std::string g = group.substr(0, group.find('>'));
      std::vector<SvgText> t = texts(group, attr(g, "font-size", 11), attr_text(g, "text-anchor"));
      const bool categorical = g.find("categorical") != std::string::npos;
      if (axis[0] == 'x') {
        c.categorical_x = categorical;
        c.x_ticks = std::move(t);
      } else {
        c.categorical_y = categorical;
        c.y_ticks = std::move(t);
      }
    }
    for (std::size_t l = body.find("<g class=\"legend\""); l != std::string::npos;
         l = body.find("<g class=\"legend\"", l + 1)) {
      const std::string group = group_body(body, l);
      Rect box{1e9, 1e9, -1e9, -1e9};
      const auto rects = elements(group, "rect", false);
      if (!rects.empty()) {
        const std::string& r = rects.front().first;
        box = {attr(r, "x"), attr(r, "y"), attr(r, "x") + attr(r, "width"),
               attr(r, "y") + attr(r, "height")};
      }
      // A legend without a frame (below the plot): the extent of its entries.
      for (const SvgText& t : texts(group, attr(group, "font-size", 11), "start")) {
        if (!rects.empty()) break;
        const Rect ink = t.ink();
        box = {std::min(box.x0, ink.x0 - 33), std::min(box.y0, ink.y0), std::max(box.x1, ink.x1),
               std::max(box.y1, ink.y1)};
      }
      c.legends.push_back(box);
    }
    for (const auto& [t, text] : elements(body, "text", true)) {
      if (attr_text(t, "class") != "ref-label") continue;
      for (const SvgText& label : texts("<text " + t + ">" + text + "</text>", 10, "start")) {
        c.ref_labels.push_back(label);
      }
    }
    for (const auto& [t, unused] : elements(body, "line", false)) {
      if (attr_text(t, "class") != "ref") continue;
      if (attr(t, "x1") == attr(t, "x2")) {
        c.v_refs.push_back(attr(t, "x1"));
      } else {
        c.h_refs.push_back(attr(t, "y1"));
      }
    }
    for (const auto& [t, unused] : elements(body, "polyline", false)) {
      Polyline line;
      const std::string pts = attr_text(t, "points");
      const char* p = pts.c_str();
      char* end = nullptr;
      while (true) {
        const double px = std::strtod(p, &end);
        if (end == p || *end != ',') break;
        const double py = std::strtod(end + 1, &end);
        line.points.emplace_back(px, py);
        p = end;
      }
      c.traces.push_back(std::move(line));
    }
    out.push_back(std::move(c));
  }
  return out;
}

/// How many times `needle` occurs in `svg` ("<circle": the dots of a plot).
inline std::size_t occurrences(const std::string& svg, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t at = svg.find(needle); at != std::string::npos; at = svg.find(needle, at + 1)) {
    ++n;
  }
  return n;
}

// Does the segment a-b pass through r (Liang-Barsky)? Written here on its own, not taken from
// the chart's placement code it checks.
inline bool segment_hits(std::pair<double, double> a, std::pair<double, double> b, const Rect& r) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = b.first - a.first, dy = b.second - a.second;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a.first - r.x0, r.x1 - a.first, a.second - r.y0, r.y1 - a.second};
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
  return true;
}

// Tick values are round: multiples of one 1-2-5 step (a linear axis), or m * 10^k with m in
// 1..9 (a log axis).
inline bool round_values(const std::vector<double>& v) {
  const auto is_125 = [](double step) {
    const double m = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    return std::abs(m - 1) < 1e-6 || std::abs(m - 2) < 1e-6 || std::abs(m - 5) < 1e-6 ||
           std::abs(m - 10) < 1e-6;
  };
  if (v.size() < 2) return true;
  const double step = v[1] - v[0];
  bool linear = step > 0.0;
  for (std::size_t i = 1; i < v.size() && linear; ++i) {
    linear = std::abs(v[i] - v[i - 1] - step) <= 1e-6 * step;
  }
  if (linear) return is_125(step);
  for (const double x : v) {
    if (!(x > 0.0)) return false;
    const double m = x / std::pow(10.0, std::floor(std::log10(x) + 1e-9));
    if (std::abs(m - std::round(m)) > 1e-6) return false;
  }
  return true;
}

// A label's number: "1.5e12", "-0.25", and for offset labels the offset is not added.
inline bool label_value(const std::string& text, double& value) {
  char* end = nullptr;
  value = std::strtod(text.c_str(), &end);
  return !text.empty() && end == text.c_str() + text.size();
}

/// Every numeric axis of every chart of `svg` is readable: at least 4 labelled ticks (3 along a
/// panel side under 150 px) at round values, tick labels not overlapping each other, inside
/// their panel and the document (document_w x document_h).
inline void expect_readable_axes(const std::string& svg, double document_w, double document_h,
                                 const std::string& label) {
  const std::vector<ParsedChart> charts = parse_charts(svg);
  ASSERT_FALSE(charts.empty()) << label << ": no chart";
  for (std::size_t k = 0; k < charts.size(); ++k) {
    const ParsedChart& c = charts[k];
    const std::string where = label + ", chart " + std::to_string(k) + " (" +
                              std::to_string(static_cast<int>(c.w)) + "x" +
                              std::to_string(static_cast<int>(c.h)) + ")";
    std::vector<std::pair<Rect, std::string>> boxes;
    for (const bool x_axis : {true, false}) {
      const std::vector<SvgText>& ticks = x_axis ? c.x_ticks : c.y_ticks;
      if (x_axis && c.y_only) continue;
      if (x_axis ? c.categorical_x : c.categorical_y) {
        EXPECT_GE(ticks.size(), 1u) << where << ": categorical axis";
      } else {
        const std::size_t wanted = (x_axis ? c.w : c.h) < 150.0 ? 3u : 4u;
        std::string shown;
        for (const SvgText& t : ticks) shown += " '" + t.text + "'";
        EXPECT_GE(ticks.size(), wanted) << where << (x_axis ? ": x" : ": y") << " ticks" << shown;
        std::vector<double> values;
        for (const SvgText& t : ticks) {
          double v = 0.0;
          EXPECT_TRUE(label_value(t.text, v)) << where << ": label '" << t.text << "'";
          values.push_back(v);
        }
        // Along x the values increase to the right, along y upwards.
        std::vector<std::size_t> order(ticks.size());
        for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
        std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
          return x_axis ? ticks[a].x < ticks[b].x : ticks[a].y > ticks[b].y;
        });
        std::vector<double> sorted;
        for (const std::size_t i : order) sorted.push_back(values[i]);
        for (std::size_t i = 1; i < sorted.size(); ++i) {
          EXPECT_LT(sorted[i - 1], sorted[i]) << where << ": labels out of order";
        }
        EXPECT_TRUE(round_values(sorted))
            << where << (x_axis ? ": x" : ": y") << " values not round";
      }
      for (const SvgText& t : ticks) {
        const Rect r = t.digits();
        boxes.push_back({{r.x0 + c.x, r.y0 + c.y, r.x1 + c.x, r.y1 + c.y}, t.text});
      }
    }
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const Rect& r = boxes[i].first;
      EXPECT_TRUE(r.x0 >= c.x - 0.5 && r.x1 <= c.x + c.w + 0.5 && r.y0 >= c.y - 0.5 &&
                  r.y1 <= c.y + c.h + 0.5)
          << where << ": label '" << boxes[i].second << "' leaves its panel";
      EXPECT_TRUE(r.x0 >= -0.5 && r.x1 <= document_w + 0.5 && r.y0 >= -0.5 &&
                  r.y1 <= document_h + 0.5)
          << where << ": label '" << boxes[i].second << "' clipped by the viewBox";
      for (std::size_t j = i + 1; j < boxes.size(); ++j) {
        EXPECT_FALSE(r.overlaps(boxes[j].first)) << where << ": labels '" << boxes[i].second
                                                 << "' and '" << boxes[j].second << "' overlap";
      }
    }
  }
}

/// Reference lines are off the frame; reference labels and legends lie on no trace and on no
/// other label or legend.
inline void expect_clear_annotations(const std::string& svg, const std::string& label) {
  const std::vector<ParsedChart> charts = parse_charts(svg);
  for (std::size_t k = 0; k < charts.size(); ++k) {
    const ParsedChart& c = charts[k];
    const std::string where = label + ", chart " + std::to_string(k);
    for (const double y : c.h_refs) {
      EXPECT_GT(y, c.plot.y0 + 2.0) << where << ": a reference line on the top frame";
      EXPECT_LT(y, c.plot.y1 - 2.0) << where << ": a reference line on the bottom frame";
    }
    for (const double x : c.v_refs) {
      EXPECT_GT(x, c.plot.x0 + 2.0) << where << ": a reference line on the left frame";
      EXPECT_LT(x, c.plot.x1 - 2.0) << where << ": a reference line on the right frame";
    }
    std::vector<std::pair<Rect, std::string>> boxes;
    for (const SvgText& t : c.ref_labels) boxes.push_back({t.ink(), "label '" + t.text + "'"});
    for (const Rect& r : c.legends) boxes.push_back({r, "the legend"});
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      // Traces are clipped to the plot area: only the part of a box inside it can be hit.
      const Rect& b = boxes[i].first;
      const Rect inside{std::max(b.x0, c.plot.x0), std::max(b.y0, c.plot.y0),
                        std::min(b.x1, c.plot.x1), std::min(b.y1, c.plot.y1)};
      for (const Polyline& line : c.traces) {
        if (!(inside.x0 < inside.x1 && inside.y0 < inside.y1)) break;
        bool hit = false;
        for (std::size_t p = 1; p < line.points.size() && !hit; ++p) {
          hit = segment_hits(line.points[p - 1], line.points[p], inside);
        }
        if (line.points.size() == 1) hit = segment_hits(line.points[0], line.points[0], inside);
        EXPECT_FALSE(hit) << where << ": " << boxes[i].second << " lies on a trace";
      }
      for (std::size_t j = i + 1; j < boxes.size(); ++j) {
        EXPECT_FALSE(boxes[i].first.overlaps(boxes[j].first))
            << where << ": " << boxes[i].second << " overlaps " << boxes[j].second;
      }
    }
  }
}

}  // namespace smcsim::testing
