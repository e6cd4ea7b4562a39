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

enum class SweepMode { kGrid, kRandom, kSearch, kOptimize };
const char* mode_name(SweepMode mode);

/// One varied parameter: a JSON Pointer into the job spec.
struct SweepParameter {
  std::string pointer;     ///< e.g. "/controller/tau0"
  bool log_scale = false;  ///< grid given as {"from", "to", "steps", "scale": "log"}
};

/// A draw of Monte Carlo mode: uniform [a, b] or normal [mean, sd], scalar or per component.
struct Draw {
  /// uniform on [a, b]; normal (a, b); an integer uniform on {a, ..., b} (seeds: each robust
  /// sample's noise its own)
  enum class Kind { kUniform, kNormal, kIntegers } kind = Kind::kUniform;
  std::vector<double> a;  ///< lower ends or means
  std::vector<double> b;  ///< upper ends or standard deviations
  bool vector = false;    ///< given as arrays: the drawn value is an array of a.size()
};

/// Optimize mode: a metric to keep within limits (a failed evaluation is never feasible).
struct StudyConstraint {
  std::string metric;
  std::optional<double> min;  ///< feasible when metric >= min
  std::optional<double> max;  ///< feasible when metric <= max
};

/// How a design's metric is aggregated over its robust samples.
enum class Aggregate { kMax, kMean, kP90 };
const char* aggregate_name(Aggregate aggregate);

/// Optimize mode: every design is evaluated on the same `samples` seeded draws.
struct RobustSpec {
  std::int64_t samples = 1;
  std::uint64_t seed = 0;
  std::vector<SweepParameter> parameters;  ///< the drawn fields
  std::vector<Draw> draws;                 ///< one per parameter
  Aggregate aggregate = Aggregate::kMax;
};

/// Optimize mode: the optimisation algorithm (pagmo 2) and its settings.
struct AlgorithmSpec {
  enum class Name { kCmaes, kPso, kNsga2 } name = Name::kCmaes;  ///< "auto" resolved
  std::int64_t population = 16;
  std::uint64_t seed = 1;
};
const char* algorithm_name(AlgorithmSpec::Name name);

/// Most simulations (designs x robust samples) one study may run.
inline constexpr std::int64_t kMaxStudyBudget = 100000;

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
  // Optimize mode: `parameters` are the varied numbers (log_scale as given), within
  // [from[i], to[i]]; each design sets all of them.
  std::vector<double> from, to;
  std::vector<std::string> objectives;         ///< metric names, minimised
  std::vector<StudyConstraint> constraints;
  std::optional<RobustSpec> robust;            ///< none: a design is one simulation
  AlgorithmSpec algorithm;
  std::int64_t budget = 0;                     ///< simulations (designs x samples)
  std::string request;  ///< JSON text, keys in the order given (the grid order depends on it)

  /// Points of a grid or random sweep, the most evaluations a search can take, or the most
  /// designs a study can evaluate (budget / samples).
  [[nodiscard]] std::int64_t total_points() const;
  /// Simulations one point runs: the robust samples of a study, else 1.
  [[nodiscard]] std::int64_t simulations_per_point() const;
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
/// Throws ApiError / InputError like a job body would. For a study this is the design on the
/// nominal plant (no robust draws): what its trace and plots show.
JobSpec point_job(const SweepSpec& spec, const nlohmann::json& values);

/// The values of the robust draws of a study, one array (a value per drawn field) per sample,
/// from its seed: the same for every design. Empty without `robust`.
std::vector<nlohmann::json> robust_draws(const SweepSpec& spec);

/// The jobs a study's design runs: one per robust sample (the design's values, then the
/// sample's draws, set on the base), or the nominal job alone without `robust`.
std::vector<JobSpec> design_jobs(const SweepSpec& spec, const nlohmann::json& values,
                                 const std::vector<nlohmann::json>& draws);

/// One finished evaluation of a search: the parameter value and the metric (nullopt when the
/// point failed, which counts as not meeting the target).
struct SearchEvaluation {
  double value = 0.0;
  std::optional<double> metric;
};

/// The next step of a search given its evaluations so far, in order. It evaluates hi first,
/// then lo, and requires that hi meets the target and lo does not; else kOutOfRange, with a
/// message giving each end's value and whether it meets the target, and what to do (lower lo,
/// raise or lower hi, or a grid when the metric is not monotone). When neither end meets it,
/// the middle of the range is evaluated first, to tell a metric that falls across the range
/// from one that dips inside it. A range that brackets the target is bisected (at the
/// geometric mean when lo > 0, so the tolerance is relative; else at the arithmetic mean)
/// until the bracket [a, b] satisfies b <= a (1 + tolerance), or b - a <= tolerance ·
/// max(|lo|, |hi|) when lo <= 0.
struct SearchStep {
  enum class Kind { kEvaluate, kFound, kOutOfRange } kind = Kind::kEvaluate;
  double value = 0.0;         ///< kEvaluate: the value to try; kFound: the smallest meeting
  double metric_value = 0.0;  ///< kFound: the metric at `value`
  std::string message;        ///< kOutOfRange: what the ends showed and what to try
};
SearchStep plan_search(const SweepSpec& spec, std::span<const SearchEvaluation> evaluations);

/// Names of the metrics a sweep can search on or plot (the keys of a job's "metrics").
const std::vector<std::string>& metric_names();
/// Whether `name` is one of metric_names().
bool is_metric(const std::string& name);
/// metric_names() joined with ", ", for error messages.
std::string metric_list();

}  // namespace smcsim::server
