#pragma once
// Design studies (optimize mode of POST /v1/sweeps): the planner that turns a study's stored
// evaluations into its next batch of designs, and the summaries of a study (best design,
// Pareto front, convergence). Pure: no store, no threads. The optimisation itself is pagmo 2's
// (CMA-ES, generational PSO, NSGA-II); only study.cpp includes pagmo.
//
// Determinism without extra machinery: the planner is a function of the spec and of the
// evaluations in point order. It steps the algorithm one generation at a time; to learn which
// designs a generation asks for, it runs the generation on a copy of the algorithm and the
// population, answering the designs it has not evaluated yet with placeholders and recording
// them (a generation's designs depend only on the state before it, never on the fitness of
// its own members). Once those designs are evaluated, the same generation runs for real and
// its state is kept. Replaying stored evaluations after a restart is the same computation.

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sweeps/sweep_spec.hpp"

namespace smcsim::server {

/// One evaluated design: the value of each varied parameter (in spec order) and its metrics
/// aggregated over the robust samples; nullopt when a simulation of it failed or diverged.
struct DesignEvaluation {
  std::vector<double> values;
  std::optional<nlohmann::json> metrics;  ///< metric name -> number or null
};

/// A stored point as the planner sees it: `values` is its JSON array text, `metrics` the JSON
/// text of a succeeded point's metrics (nullopt for a failed one).
DesignEvaluation design_evaluation(const std::string& values,
                                   const std::optional<std::string>& metrics);

/// A design judged against the study: feasible when it ran and meets every constraint; the
/// objective values (minimised) when feasible; `violation` is the summed relative excess over
/// the constraints (infinite when it failed or a metric is missing).
struct DesignScore {
  bool feasible = false;
  std::vector<double> objectives;
  double violation = 0.0;
};
DesignScore score_design(const SweepSpec& spec, const DesignEvaluation& evaluation);

/// A design's metrics aggregated over its samples (max, mean or p90 per metric; p90 is the
/// linear interpolation between order statistics at 0.9 (n - 1)). A metric that is null in any
/// sample is null in the aggregate. One sample: its metrics unchanged.
nlohmann::json aggregate_metrics(const SweepSpec& spec, const std::vector<nlohmann::json>& samples);

/// The value of parameter i at u in [0, 1] of its box (geometric on a log scale; both ends
/// exact).
double design_value(const SweepSpec& spec, std::size_t i, double u);

struct StudyStep {
  enum class Kind { kEvaluate, kDone } kind = Kind::kDone;
  std::vector<std::vector<double>> designs;  ///< kEvaluate: the next batch, in point order
  std::string reason;                        ///< kDone: "budget" or "converged"
};

/// Steps a study's algorithm. next() takes the evaluations that came since the last call (in
/// point order, whole batches as it asked for them) and returns the next batch, or kDone when
/// the budget is spent or the algorithm has converged. Throws std::logic_error when the
/// evaluations are not those it asked for (a database written by another planner).
class StudyPlanner {
 public:
  explicit StudyPlanner(std::shared_ptr<const SweepSpec> spec);
  ~StudyPlanner();
  StudyPlanner(const StudyPlanner&) = delete;
  StudyPlanner& operator=(const StudyPlanner&) = delete;

  StudyStep next(std::span<const DesignEvaluation> fresh);
  /// Evaluations consumed so far: the next call's `fresh` starts at this point number.
  [[nodiscard]] std::size_t consumed() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// The pure form: a new planner fed every evaluation at once.
StudyStep plan_study(const SweepSpec& spec, std::span<const DesignEvaluation> evaluations);

/// GET /v1/sweeps/{id}'s `result` of a study: evaluations, simulations, feasible, and `best`
/// (one objective: the feasible design of least objective, the lowest point on ties) or
/// `pareto` (several: the non-dominated feasible designs, in point order), each as {n, values,
/// metrics, objectives}.
nlohmann::json summarize_study(const SweepSpec& spec,
                               std::span<const DesignEvaluation> evaluations);

/// The convergence of a study: after each batch of `population` designs (and after the last
/// design), the simulations so far and the best feasible objective (one objective) or the
/// hypervolume of the feasible front (several, objectives scaled to [0, 1] over all feasible
/// designs, reference point 1.1 in each). nullopt until a design is feasible.
struct ConvergencePoint {
  std::int64_t simulations = 0;
  std::optional<double> value;
};
std::vector<ConvergencePoint> study_convergence(const SweepSpec& spec,
                                                std::span<const DesignEvaluation> evaluations);

/// Index of the feasible design of least (first) objective, the lowest on ties; none when no
/// design is feasible.
std::optional<std::size_t> best_design(std::span<const DesignScore> scores);

/// Indices (into `scores`) of the feasible designs no other feasible design dominates; of
/// designs with equal objectives (a design evaluated again) only the first.
std::vector<std::size_t> pareto_front(std::span<const DesignScore> scores);

}  // namespace smcsim::server
