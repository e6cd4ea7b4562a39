#pragma once
// Axis ticks: round values (1-2-5 steps, decades on a log axis) and labels that fit the axis,
// for every numeric axis of every plot; the label width estimate the layout uses.
// Pure computation, no I/O.

#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace smcsim::plots {

/// A data range, empty until a finite value is added.
struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v);  ///< NaN and infinities are left out
  [[nodiscard]] bool empty() const { return lo > hi; }
};

/// The range an axis shows for `r`: [-1, 1] ([1e-3, 1] on a log axis) when empty; around a
/// constant (to 1e-9 of its value) 10 % of its value either side (a decade on a log axis; ±1
/// around 0). Else `r`.
Range drawable(Range r, bool log);

/// px from the start of an axis `length` px long showing [lo, hi] (log10 on a log axis, where
/// v <= lo maps to 0).
double axis_position(double v, double lo, double hi, bool log, double length);

/// Tick label text with as many decimals as `step` needs ("0.002" for a step of 0.001), or
/// in short exponent form ("1.5e12", "5e-4") when |value| >= 1e5 or 0 < |value| < 1e-3.
std::string tick_label(double value, double step);

/// Width in px of `text` at font size `size`: an upper bound of its advance width in DejaVu
/// Sans, Verdana and Arial (per character class: digits 0.64 em, '.' 0.37 em, '-' 0.44 em, ...),
/// for laying out labels that must neither overlap nor be clipped.
double text_width(std::string_view text, double size);

/// `text` cut at a character boundary and ended with "…" so that it is at most `room` px wide at
/// `size` ("…" alone when nothing else fits); `text` itself when it fits.
std::string shortened(std::string text, double room, double size);

/// What an axis needs of its ticks.
struct TickRequest {
  double lo = 0.0;  ///< data range to cover, in data units (lo == hi: widened)
  double hi = 1.0;
  double length = 100.0;   ///< px along the axis
  bool horizontal = true;  ///< x axis: labels side by side; else stacked (y axis)
  bool log = false;        ///< lo and hi > 0, ticks on decades (or 1-2-5 within them)
  bool extend = false;     ///< widen the range to the outer ticks (decades on a log axis)
  int min_ticks = 4;       ///< fewest labelled ticks wanted
  double font = 11.0;      ///< preferred label size, px (smaller ones are tried if needed)
  double before = 0.0;     ///< px available to labels before the start of the axis
  double after = 0.0;      ///< px available to labels after its end
  double max_label = 0.0;  ///< > 0: no label wider than this, px (a y axis' margin)
};

/// Round tick values and their labels. The labels fit: along the axis each one's extent (its
/// width on x, its font size on y, centred on the tick) stays within [-before, length + after]
/// (ticks whose labels would not are dropped) and leaves a gap to the next. Among the 1-2-5
/// steps (decades, 1-3, 1-2-5 or 1..9 per decade, or linear steps, on a log axis) that give
/// `min_ticks`, the finest with comfortable room (80 px on x, 38 px on y) is taken, else the
/// coarsest that stretches an extended range at most 2.5 times. Failing that: smaller fonts
/// (down to 8 px), labels relative to an offset, labels in units of a power of ten (the `note`
/// says so), and last a tight axis extended to its outer ticks. With extension and `length` of
/// at least 120 px on x (60 px on y; 40 px for 3 ticks) `min_ticks` is always met.
struct AxisTicks {
  double lo = 0.0;  ///< the axis range (extended when asked)
  double hi = 1.0;
  bool log = false;
  std::vector<double> values;       ///< increasing, within [lo, hi]
  std::vector<std::string> labels;  ///< one per value
  double font = 11.0;               ///< label size, px
  std::string note;                 ///< ", relative to 1000" when labels are offsets from it
  /// px along the axis of `v` from its start.
  [[nodiscard]] double offset_of(double v, double length) const;
};
AxisTicks axis_ticks(const TickRequest& request);

}  // namespace smcsim::plots
