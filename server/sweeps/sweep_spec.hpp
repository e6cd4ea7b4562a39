#pragma once
// The sweep specification (POST /v1/sweeps body, schemas/sweep.schema.json): parsing, the
// expansion of grid and random sweeps into points, and the bisection of search sweeps.
// Pure: no store, no threads; the worker pool and the routes build on it.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jobs/job_spec.hpp"

namespace smcsim::server {

/// Most points one sweep may hold (422 above, with the count).
inline constexpr std::int64_t kMaxSweepPoints = 10000;
/// Most bisection steps of a search, whatever its tolerance.
inline constexpr int kMaxSearchSteps = 60;

enum class SweepMode { kGrid, kRandom, kSearch };
const char* mode_name(SweepMode mode);

/// One varied parameter: a JSON Pointer into the job spec.
struct SweepParameter {
  std::string pointer;     ///< e.g. "/controller/tau0"
  bool log_scale = false;  ///< grid given as {"from", "to", "steps", "scale": "log"}
};

/// A draw of Monte Carlo mode: uniform [a, b] or normal [mean, sd], scalar or per component.
struct Draw {
  enum class Kind { kUniform, kNormal } kind = Kind::kUniform;
  std::vector<double> a;  ///< lower ends or means
  std::vector<double> b;  ///< upper ends or standard deviations
  bool vector = false;    ///< given as arrays: the drawn value is an array of a.size()
};

/// A parsed sweep. `request` is the normalized body (every field present, defaults filled, the
/// base complete): parse_sweep_spec_text() of its text gives the same sweep back, which is what
/// the store keeps.
struct SweepSpec {
  std::optional<std::string> name;
  SweepMode mode = SweepMode::kGrid;
  /// The job spec the pointers apply to: the parsed base with every field explicit, except
  /// simulation.duration and initial_state when the base left them to their defaults (so a
  /// point that varies the trajectory gets its own).
  nlohmann::json base;
  std::vector<SweepParameter> parameters;                ///< grid: in the order given; search: one
  std::vector<std::vector<nlohmann::json>> grid_values;  ///< grid: the values of each parameter
  std::vector<Draw> draws;                               ///< random: one per parameter
  std::int64_t samples = 0;                              ///< random
  std::uint64_t seed = 0;                                ///< random
  double lo = 0.0, hi = 0.0;                             ///< search range of the parameter
  std::string metric;                                    ///< search: a metric name
  double target = 0.0;                                   ///< search: metric <= target meets it
  double tolerance = 0.01;                               ///< search: relative on the parameter
  std::string request;  ///< JSON text, keys in the order given (the grid order depends on it)

  /// Points of a grid or random sweep, or the most evaluations a search can take.
  [[nodiscard]] std::int64_t total_points() const;
};

/// Strict parse of a sweep body: 400 for shape errors, 422 for values (with JSON Pointers into
/// the body). Unless `validate_points` is false (a spec the store already holds), every grid
/// and random point is built and validated like a job here, so an invalid point fails the
/// whole request before anything runs.
SweepSpec parse_sweep_spec_text(const std::string& text, bool validate_points = true);

/// The parameter values of every point, in order: for a grid the Cartesian product with the
/// last parameter varying fastest, for random mode the seeded draws (a portable generator:
/// the same seed gives the same points on every platform). Empty for search mode. Each entry
/// is an array with one value per parameter.
std::vector<nlohmann::json> expand_points(const SweepSpec& spec);

/// The job a point runs: the base with the point's values set, parsed and resolved.
/// Throws ApiError / InputError like a job body would.
JobSpec point_job(const SweepSpec& spec, const nlohmann::json& values);

/// One finished evaluation of a search: the parameter value and the metric (nullopt when the
/// point failed, which counts as not meeting the target).
struct SearchEvaluation {
  double value = 0.0;
  std::optional<double> metric;
};

/// The next step of a search given its evaluations so far, in order. It evaluates hi first,
/// then lo, and requires that hi meets the target and lo does not; then it bisects (at the
/// geometric mean when lo > 0, so the tolerance is relative; else at the arithmetic mean)
/// until the bracket [a, b] satisfies b <= a (1 + tolerance), or b - a <= tolerance ·
/// max(|lo|, |hi|) when lo <= 0.
struct SearchStep {
  enum class Kind { kEvaluate, kFound, kOutOfRange } kind = Kind::kEvaluate;
  double value = 0.0;         ///< kEvaluate: the value to try; kFound: the smallest meeting
  double metric_value = 0.0;  ///< kFound: the metric at `value`
  std::string message;        ///< kOutOfRange: which end of the range is wrong
};
SearchStep plan_search(const SweepSpec& spec, std::span<const SearchEvaluation> evaluations);

/// Names of the metrics a sweep can search on or plot (the keys of a job's "metrics").
const std::vector<std::string>& metric_names();
/// Whether `name` is one of metric_names().
bool is_metric(const std::string& name);
/// metric_names() joined with ", ", for error messages.
std::string metric_list();

}  // namespace smcsim::server
