#include "plots/ticks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>

namespace smcsim::plots {

void Range::add(double v) {
  if (!std::isfinite(v)) return;
  lo = std::min(lo, v);
  hi = std::max(hi, v);
}

Range drawable(Range r, bool log) {
  if (r.empty()) return log ? Range{1e-3, 1.0} : Range{-1.0, 1.0};
  // Constant to round-off: a span below 1e-9 of the values cannot be labelled distinctly.
  if (r.hi - r.lo <= 1e-9 * std::max(std::abs(r.lo), std::abs(r.hi))) {
    const double c = 0.5 * (r.lo + r.hi);
    if (log) return {c / 10.0, c * 10.0};
    const double d = c == 0.0 ? 1.0 : std::abs(c) * 0.1;
    return {c - d, c + d};
  }
  return r;
}

double axis_position(double v, double lo, double hi, bool log, double length) {
  if (log) {
    const double l = std::log10(std::max(v, lo));
    return (l - std::log10(lo)) / (std::log10(hi) - std::log10(lo)) * length;
  }
  return (v - lo) / (hi - lo) * length;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Decimals a fixed-point label needs for ticks `step` apart (a 1-2-5 step: exact).
int decimals_for(double step) {
  return std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
}

std::string fixed_label(double v, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", std::min(decimals, 20), v);
  std::string s = buffer;
  // A negative value that rounds to zero prints as "-0.00".
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

// "1.5e12", "5e-4": the mantissa with the digits the step needs, no '+', no leading zeros.
std::string exponent_label(double v, double step) {
  if (v == 0.0) return "0";
  const int e = static_cast<int>(std::floor(std::log10(std::abs(v)) + 1e-9));
  const int es = static_cast<int>(std::floor(std::log10(step) + 1e-9));
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*e", std::clamp(e - es, 0, 15), v);
  std::string s = buffer;
  const std::size_t at = s.find('e');
  std::string mantissa = s.substr(0, at);
  if (mantissa.find('.') != std::string::npos) {
    while (mantissa.back() == '0') mantissa.pop_back();
    if (mantissa.back() == '.') mantissa.pop_back();
  }
  return mantissa + "e" + std::to_string(std::atoi(s.c_str() + at + 1));
}

bool exponent_form(double max_abs) {
  return max_abs >= 1e5 || (max_abs > 0.0 && max_abs < 1e-3);
}

// Labels of ticks `step` apart, all in one form (decided by the largest).
std::vector<std::string> linear_labels(const std::vector<double>& values, double step) {
  double max_abs = step;
  for (const double v : values) max_abs = std::max(max_abs, std::abs(v));
  const bool e = exponent_form(max_abs);
  const int decimals = decimals_for(step);
  std::vector<std::string> out;
  out.reserve(values.size());
  for (const double v : values)
    out.push_back(e ? exponent_label(v, step) : fixed_label(v, decimals));
  return out;
}

// A tick of a log axis, m * 10^k: "0.002", "200", "1e-5", "2e6".
std::string log_label(double v) {
  const double k = std::floor(std::log10(v) + 1e-9);
  const double decade = std::pow(10.0, k);
  if (exponent_form(v)) return exponent_label(v, decade);
  return fixed_label(v, static_cast<int>(std::max(0.0, -k)));
}

// One set of ticks the axis could take.
struct Candidate {
  double lo, hi;               // the axis range with these ticks
  std::vector<double> values;  // increasing
  double step = 0.0;           // linear step; 0: log labels
};

// Multiples of `step` within [a, b], exact zero kept exact.
std::vector<double> multiples(double a, double b, double step) {
  std::vector<double> out;
  const double first = std::ceil(a / step - 1e-9), last = std::floor(b / step + 1e-9);
  for (double k = first; k <= last; k += 1.0) {
    const double v = k * step;
    out.push_back(std::abs(v) < step * 1e-9 ? 0.0 : std::clamp(v, a, b));
  }
  return out;
}

std::vector<Candidate> linear_candidates(double lo, double hi, bool extend) {
  std::vector<Candidate> out;
  const double span = hi - lo;
  const int e0 = static_cast<int>(std::floor(std::log10(span / 100.0)));
  const int e1 = static_cast<int>(std::ceil(std::log10(span))) + 1;
  for (int e = e1; e >= e0; --e) {  // coarse to fine
    for (const double m : {5.0, 2.0, 1.0}) {
      const double step = m * std::pow(10.0, e);
      if (span / step > 100.0) continue;
      Candidate c{lo, hi, {}, step};
      if (extend) {
        c.lo = std::floor(lo / step + 1e-9) * step;
        c.hi = std::ceil(hi / step - 1e-9) * step;
        if (c.lo == c.hi) continue;
      }
      c.values = multiples(c.lo, c.hi, step);
      if (c.values.size() >= 2) out.push_back(std::move(c));
    }
  }
  return out;
}

std::vector<Candidate> log_candidates(double lo, double hi, bool extend) {
  if (extend) {
    lo = std::pow(10.0, std::floor(std::log10(lo) + 1e-9));
    hi = std::pow(10.0, std::ceil(std::log10(hi) - 1e-9));
    if (hi <= lo) hi = lo * 10.0;
  }
  const double k0 = std::ceil(std::log10(lo) - 1e-9), k1 = std::floor(std::log10(hi) + 1e-9);
  const auto inside = [&](double v) { return v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9); };
  std::vector<Candidate> out;
  for (const double every :
       {100.0, 50.0, 25.0, 20.0, 10.0, 9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0}) {
    Candidate c{lo, hi, {}, 0.0};
    for (double k = std::ceil(k0 / every) * every; k <= k1; k += every) {
      c.values.push_back(std::clamp(std::pow(10.0, k), lo, hi));
    }
    if (c.values.size() >= 2) out.push_back(std::move(c));
  }
  for (const std::vector<double>& mantissas :
       {std::vector<double>{1, 3}, std::vector<double>{1, 2, 5},
        std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9}}) {
    Candidate c{lo, hi, {}, 0.0};
    for (double k = k0 - 1; k <= k1; k += 1.0) {
      for (const double m : mantissas) {
        const double v = m * std::pow(10.0, k);
        if (inside(v)) c.values.push_back(std::clamp(v, lo, hi));
      }
    }
    if (c.values.size() >= 2) out.push_back(std::move(c));
  }
  // Less than a decade or so: linear steps read better than 1-2-5 sets with one or two ticks.
  if (hi / lo < 30.0) {
    for (Candidate& c : linear_candidates(lo, hi, false)) {
      if (c.values.front() > 0.0) out.push_back(std::move(c));
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
    return a.values.size() < b.values.size();
  });
  return out;
}

// Half the extent of a label along the axis.
double half_extent(const std::string& label, const TickRequest& r, double font) {
  return r.horizontal ? 0.5 * text_width(label, font) : 0.5 * font;
}

// Drops the first and last ticks while their labels would leave the room the axis has.
void drop_clipped_ends(std::vector<double>& values, std::vector<double>& pos,
                       std::vector<std::string>& labels, const TickRequest& r, double font) {
  while (!pos.empty() && pos.back() + half_extent(labels.back(), r, font) > r.length + r.after) {
    values.pop_back();
    pos.pop_back();
    labels.pop_back();
  }
  std::size_t first = 0;
  while (first < pos.size() && pos[first] - half_extent(labels[first], r, font) < -r.before) {
    ++first;
  }
  const auto cut = static_cast<std::ptrdiff_t>(first);
  values.erase(values.begin(), values.begin() + cut);
  pos.erase(pos.begin(), pos.begin() + cut);
  labels.erase(labels.begin(), labels.begin() + cut);
}

// The smallest spacing of the labels along the axis when none overlaps the next, else a
// negative number.
double fit(const std::vector<double>& pos, const std::vector<std::string>& labels,
           const TickRequest& r, double font) {
  double previous_end = -kInf, spacing = kInf;
  const double gap = r.horizontal ? 0.5 * font : 0.25 * font;
  for (std::size_t i = 0; i < pos.size(); ++i) {
    const double half = half_extent(labels[i], r, font);
    if (i > 0 && pos[i] - half < previous_end + gap) return -1.0;
    if (i > 0) spacing = std::min(spacing, pos[i] - pos[i - 1]);
    previous_end = pos[i] + half;
  }
  return pos.size() >= 2 ? spacing : -1.0;
}

}  // namespace

double AxisTicks::offset_of(double v, double length) const {
  return axis_position(v, lo, hi, log, length);
}

double text_width(std::string_view text, double size) {
  double em = 0.0;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if ((c & 0xC0) == 0x80) continue;  // a UTF-8 continuation byte
    if (c >= 0x80) {
      em += 1.0;  // ·, ², τ, −, ×, …: at most 1 em
    } else if (c >= '0' && c <= '9') {
      em += 0.64;
    } else if (std::string_view(".,:;'|!ilj ").find(ch) != std::string_view::npos) {
      em += 0.37;
    } else if (std::string_view("-I").find(ch) != std::string_view::npos) {
      em += 0.44;
    } else if (std::string_view("()[]/\\frt").find(ch) != std::string_view::npos) {
      em += 0.5;
    } else if (std::string_view("mwMW%@").find(ch) != std::string_view::npos) {
      em += 1.1;
    } else if (c >= 'a' && c <= 'z') {
      em += 0.64;
    } else {
      em += 0.84;  // capitals, + = < > ~ # & and the rest
    }
  }
  return em * size;
}

std::string shortened(std::string text, double room, double size) {
  if (text_width(text, size) <= room) return text;
  while (!text.empty() && text_width(text + "…", size) > room) {
    while (!text.empty() && (static_cast<unsigned char>(text.back()) & 0xC0) == 0x80) {
      text.pop_back();  // continuation bytes, then the character's first byte
    }
    if (!text.empty()) text.pop_back();
  }
  return text + "…";
}

std::string tick_label(double value, double step) {
  return exponent_form(std::max(std::abs(value), step)) ? exponent_label(value, step)
                                                        : fixed_label(value, decimals_for(step));
}

namespace {

// The labels of one candidate in one mode; empty when the mode does not apply to it.
enum class Mode { kPlain, kOffset, kScaled };

struct Labelled {
  std::vector<std::string> labels;
  double offset = 0.0;  // labels are (value - offset) / unit
  double unit = 1.0;
};

bool label(const Candidate& c, Mode mode, bool log, Labelled& out) {
  out = Labelled{};
  if (mode == Mode::kPlain) {
    if (c.step > 0.0) {
      out.labels = linear_labels(c.values, c.step);
    } else {
      for (const double v : c.values) out.labels.push_back(log_label(v));
    }
    return true;
  }
  if (log) {
    if (mode == Mode::kOffset) return false;
    // In units of the decade below the range: "1", "1.5", "2" x 1e-12.
    out.unit = std::pow(10.0, std::floor(std::log10(c.lo) + 1e-9));
    for (const double v : c.values) {
      out.labels.push_back(c.step > 0.0 ? fixed_label(v / out.unit, decimals_for(c.step / out.unit))
                                        : log_label(v / out.unit));
    }
    return true;
  }
  const double p = std::pow(10.0, std::ceil(std::log10(c.hi - c.lo)));
  out.offset = std::floor(c.lo / p + 1e-9) * p;
  if (mode == Mode::kOffset) {
    if (out.offset == 0.0) return false;  // the same as plain
    std::vector<double> shifted;
    for (const double v : c.values) shifted.push_back(v - out.offset);
    out.labels = linear_labels(shifted, c.step);
    return true;
  }
  // Small integers: multiples of the step's power of ten above the offset.
  out.unit = std::pow(10.0, std::floor(std::log10(c.step) + 1e-9));
  for (const double v : c.values) out.labels.push_back(fixed_label((v - out.offset) / out.unit, 0));
  return true;
}

std::string compact(std::string s) {
  if (s.find('.') != std::string::npos && s.find('e') == std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  return s;
}

std::optional<AxisTicks> choose(const TickRequest& r, const Range& range) {
  const std::vector<Candidate> candidates = r.log ? log_candidates(range.lo, range.hi, r.extend)
                                                  : linear_candidates(range.lo, range.hi, r.extend);
  const double comfort = r.horizontal ? 80.0 : 38.0;
  const double span = r.log ? std::log10(range.hi / range.lo) : range.hi - range.lo;
  // Labels as they are; relative to an offset (a narrow range far from zero); in units of a
  // power of ten (the axis title says which). Each at the preferred size, then smaller.
  struct Attempt {
    double font;
    Mode mode;
  };
  std::vector<Attempt> attempts;
  for (const double f : {r.font, r.font - 1.0, r.font - 2.0}) {
    if (f >= 8.0) attempts.push_back({f, Mode::kPlain});
  }
  for (const double f : {r.font, r.font - 2.0}) {
    if (f >= 8.0) attempts.push_back({f, Mode::kOffset});
  }
  attempts.push_back({8.0, Mode::kPlain});
  attempts.push_back({8.0, Mode::kOffset});
  attempts.push_back({r.font, Mode::kScaled});
  attempts.push_back({8.0, Mode::kScaled});

  struct Fitted {
    const Candidate* c;
    std::vector<double> values;
    Labelled labelled;
    double spacing;
  };
  for (const Attempt& a : attempts) {
    std::vector<Fitted> fitted;  // coarse to fine
    for (const Candidate& c : candidates) {
      // Labels have at least one digit: skip sets that cannot fit before formatting them.
      const double least = r.horizontal ? 0.64 * a.font + 0.5 * a.font : 1.25 * a.font;
      if (static_cast<double>(c.values.size()) * least > r.length + r.before + r.after) continue;
      Labelled l;
      if (!label(c, a.mode, r.log, l)) continue;
      if (r.max_label > 0.0) {
        double widest = 0.0;
        for (const std::string& s : l.labels) widest = std::max(widest, text_width(s, a.font));
        if (widest > r.max_label) continue;
      }
      std::vector<double> values = c.values, pos;
      for (const double v : values) pos.push_back(axis_position(v, c.lo, c.hi, r.log, r.length));
      drop_clipped_ends(values, pos, l.labels, r, a.font);
      const double spacing = fit(pos, l.labels, r, a.font);
      if (spacing < 0.0 || static_cast<int>(values.size()) < r.min_ticks) continue;
      fitted.push_back({&c, std::move(values), std::move(l), spacing});
    }
    if (fitted.empty()) continue;
    // Among the sets that stretch an extended range least (at most 1.35 times the data's, when
    // there are such; else 2.5 times): the finest comfortable one, else the coarsest; else the
    // finest of all.
    const auto stretch = [&](const Fitted& f) {
      return (r.log ? std::log10(f.c->hi / f.c->lo) : f.c->hi - f.c->lo) / span;
    };
    const Fitted* pick = nullptr;
    for (const double limit : {1.35, 2.5}) {
      for (auto it = fitted.rbegin(); it != fitted.rend() && !pick; ++it) {
        if (it->spacing >= comfort && stretch(*it) <= limit) pick = &*it;
      }
      for (auto it = fitted.begin(); it != fitted.end() && !pick; ++it) {
        if (stretch(*it) <= limit) pick = &*it;
      }
      if (pick) break;
    }
    if (!pick) pick = &fitted.back();
    AxisTicks t;
    t.lo = pick->c->lo;
    t.hi = pick->c->hi;
    t.log = r.log;
    t.values = pick->values;
    t.labels = pick->labelled.labels;
    t.font = a.font;
    if (pick->labelled.unit != 1.0) {
      t.note = ", in units of " + exponent_label(pick->labelled.unit, pick->labelled.unit);
    }
    if (pick->labelled.offset != 0.0) {
      const double p = std::pow(10.0, std::ceil(std::log10(t.hi - t.lo)));
      t.note += ", relative to " + compact(tick_label(pick->labelled.offset, p));
    }
    return t;
  }
  return std::nullopt;
}

}  // namespace

AxisTicks axis_ticks(const TickRequest& request) {
  TickRequest r = request;
  Range range;
  range.add(std::min(r.lo, r.hi));
  range.add(std::max(r.lo, r.hi));
  if (r.log && !range.empty() && range.lo <= 0.0) range = Range{};
  range = drawable(range, r.log);
  r.length = std::max(r.length, 1.0);
  if (std::optional<AxisTicks> t = choose(r, range)) return *t;
  // A tight axis too short for enough ticks inside it is widened to its outer ticks.
  if (!r.extend) {
    r.extend = true;
    if (std::optional<AxisTicks> t = choose(r, range)) return *t;
  }
  // Nothing fits (an axis a few pixels long): as many ticks as fit, else none.
  for (r.min_ticks = std::min(r.min_ticks, 3) - 1; r.min_ticks >= 1; --r.min_ticks) {
    if (std::optional<AxisTicks> t = choose(r, range)) return *t;
  }
  AxisTicks t;
  t.lo = range.lo;
  t.hi = range.hi;
  t.log = r.log;
  t.font = 8.0;
  return t;
}

}  // namespace smcsim::plots
