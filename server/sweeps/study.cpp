#include "sweeps/study.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <pagmo/algorithm.hpp>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/algorithms/nsga2.hpp>
#include <pagmo/algorithms/pso_gen.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <pagmo/utils/hypervolume.hpp>

namespace smcsim::server {
namespace {

using nlohmann::json;

// Infeasible designs rank behind every feasible one, and among themselves by how far they miss
// (Deb's rule as a penalty): every objective a feasible design can have is far below this.
constexpr double kInfeasible = 1e12;
constexpr double kFailedViolation = 1e6;

// What the algorithm asks for and the planner answers. Shared by every copy of the problem
// (pagmo copies the user problem into each population).
struct Oracle {
  const SweepSpec* spec = nullptr;
  std::span<const DesignEvaluation> known;  // evaluations of designs base .. base + size - 1
  std::size_t base = 0;
  std::size_t next = 0;                       // point number of the next design asked for
  std::size_t limit = 0;                      // designs the budget allows
  std::vector<std::vector<double>> recorded;  // asked for, not evaluated yet (within limit)
  bool over_budget = false;                   // a design beyond the budget was asked for
};

std::vector<double> values_of(const SweepSpec& spec, const pagmo::vector_double& u) {
  std::vector<double> v(u.size());
  for (std::size_t i = 0; i < u.size(); ++i) v[i] = design_value(spec, i, u[i]);
  return v;
}

pagmo::vector_double fitness_of(const SweepSpec& spec, const DesignEvaluation& e) {
  const DesignScore score = score_design(spec, e);
  if (score.feasible) return score.objectives;
  return pagmo::vector_double(spec.objectives.size(),
                              kInfeasible + std::min(score.violation, kFailedViolation));
}

// The user problem: the unit box, one dimension per varied parameter (log scales are mapped in
// design_value), fitness from the oracle.
struct StudyProblem {
  std::shared_ptr<Oracle> oracle;

  pagmo::vector_double fitness(const pagmo::vector_double& u) const {
    Oracle& o = *oracle;
    const std::size_t n = o.next++;
    const std::vector<double> values = values_of(*o.spec, u);
    if (n < o.base) throw std::logic_error("the study planner went back to a consumed design");
    if (n - o.base < o.known.size()) {
      const DesignEvaluation& e = o.known[n - o.base];
      if (e.values != values) {
        throw std::logic_error("stored point " + std::to_string(n) +
                               " is not the design the planner asks for (a database from "
                               "another version of the planner?)");
      }
      return fitness_of(*o.spec, e);
    }
    if (n >= o.limit) {
      o.over_budget = true;
    } else {
      o.recorded.push_back(values);
    }
    return pagmo::vector_double(o.spec->objectives.size(), 0.0);  // a placeholder, discarded
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    const std::size_t d = oracle->spec->parameters.size();
    return {pagmo::vector_double(d, 0.0), pagmo::vector_double(d, 1.0)};
  }
  pagmo::vector_double::size_type get_nobj() const { return oracle->spec->objectives.size(); }
  std::string get_name() const { return "smcsim design study"; }
};

pagmo::algorithm make_algorithm(const AlgorithmSpec& a) {
  const auto seed = static_cast<unsigned>(a.seed);
  switch (a.name) {
    case AlgorithmSpec::Name::kCmaes:
      // One generation per evolve(); memory keeps the adapted mean, covariance and step size
      // between calls; force_bounds keeps every design inside the box.
      return pagmo::algorithm{pagmo::cmaes(1, -1, -1, -1, -1, 0.3, 1e-6, 1e-6, true, true, seed)};
    case AlgorithmSpec::Name::kPso:
      // Generational PSO: a generation's particles move together, then are evaluated.
      return pagmo::algorithm{pagmo::pso_gen(1, 0.7298, 2.05, 2.05, 0.5, 5u, 2u, 4u, true, seed)};
    case AlgorithmSpec::Name::kNsga2:
      return pagmo::algorithm{pagmo::nsga2(1, 0.95, 10.0, 0.01, 50.0, seed)};
  }
  throw std::logic_error("unknown algorithm");
}

double percentile90(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const double pos = 0.9 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

json values_json(const SweepSpec& spec, const std::vector<double>& values) {
  json out = json::object();
  for (std::size_t i = 0; i < spec.parameters.size(); ++i)
    out[spec.parameters[i].pointer] = values[i];
  return out;
}

json design_json(const SweepSpec& spec, std::size_t n, const DesignEvaluation& e,
                 const DesignScore& score) {
  return {{"n", n},
          {"values", values_json(spec, e.values)},
          {"metrics", e.metrics ? *e.metrics : json(nullptr)},
          {"objectives", score.objectives}};
}

}  // namespace

DesignEvaluation design_evaluation(const std::string& values,
                                   const std::optional<std::string>& metrics) {
  DesignEvaluation e;
  e.values = json::parse(values).get<std::vector<double>>();
  if (metrics) e.metrics = json::parse(*metrics);
  return e;
}

double design_value(const SweepSpec& spec, std::size_t i, double u) {
  u = std::clamp(u, 0.0, 1.0);
  if (u == 0.0) return spec.from[i];
  if (u == 1.0) return spec.to[i];
  if (spec.parameters[i].log_scale) return spec.from[i] * std::pow(spec.to[i] / spec.from[i], u);
  return spec.from[i] + (spec.to[i] - spec.from[i]) * u;
}

DesignScore score_design(const SweepSpec& spec, const DesignEvaluation& e) {
  DesignScore score;
  if (!e.metrics) {
    score.violation = std::numeric_limits<double>::infinity();
    return score;
  }
  const auto metric = [&](const std::string& name) -> std::optional<double> {
    const auto it = e.metrics->find(name);
    if (it == e.metrics->end() || !it->is_number()) return std::nullopt;
    return it->get<double>();
  };
  for (const StudyConstraint& c : spec.constraints) {
    const std::optional<double> v = metric(c.metric);
    if (!v) {
      score.violation = std::numeric_limits<double>::infinity();
      return score;
    }
    // Relative to the limit, so constraints in mm and in N·m weigh alike.
    if (c.max && *v > *c.max) score.violation += (*v - *c.max) / std::max(std::abs(*c.max), 1e-12);
    if (c.min && *v < *c.min) score.violation += (*c.min - *v) / std::max(std::abs(*c.min), 1e-12);
  }
  for (const std::string& name : spec.objectives) {
    const std::optional<double> v = metric(name);
    if (!v) {
      score.violation = std::numeric_limits<double>::infinity();
      score.objectives.clear();
      return score;
    }
    score.objectives.push_back(*v);
  }
  score.feasible = score.violation == 0.0;
  if (!score.feasible) score.objectives.clear();
  return score;
}

json aggregate_metrics(const SweepSpec& spec, const std::vector<json>& samples) {
  if (samples.size() == 1) return samples.front();
  const Aggregate how = spec.robust ? spec.robust->aggregate : Aggregate::kMax;
  json out = json::object();
  for (const std::string& name : metric_names()) {
    std::vector<double> v;
    bool missing = false;
    for (const json& s : samples) {
      const auto it = s.find(name);
      if (it == s.end() || !it->is_number()) {
        missing = true;
        break;
      }
      v.push_back(it->get<double>());
    }
    if (missing || v.empty()) {
      out[name] = nullptr;
      continue;
    }
    switch (how) {
      case Aggregate::kMax:
        out[name] = *std::max_element(v.begin(), v.end());
        break;
      case Aggregate::kMean: {
        double sum = 0.0;
        for (const double x : v) sum += x;
        out[name] = sum / static_cast<double>(v.size());
        break;
      }
      case Aggregate::kP90:
        out[name] = percentile90(std::move(v));
        break;
    }
  }
  return out;
}

struct StudyPlanner::State {
  std::shared_ptr<const SweepSpec> spec;
  std::shared_ptr<Oracle> oracle = std::make_shared<Oracle>();
  pagmo::algorithm algorithm;
  std::optional<pagmo::population> population;  // none before the first batch is consumed
  std::size_t consumed = 0;
  bool done = false;
  std::string reason;
};

StudyPlanner::StudyPlanner(std::shared_ptr<const SweepSpec> spec)
    : state_(std::make_unique<State>()) {
  state_->spec = std::move(spec);
  state_->oracle->spec = state_->spec.get();
  state_->oracle->limit = static_cast<std::size_t>(state_->spec->total_points());
  state_->algorithm = make_algorithm(state_->spec->algorithm);
}

StudyPlanner::~StudyPlanner() = default;

std::size_t StudyPlanner::consumed() const {
  return state_->consumed;
}

StudyStep StudyPlanner::next(std::span<const DesignEvaluation> fresh) {
  State& s = *state_;
  Oracle& o = *s.oracle;
  const SweepSpec& spec = *s.spec;
  std::size_t offset = 0;  // of fresh, consumed by this call
  while (!s.done) {
    o.known = fresh.subspan(offset);
    o.base = s.consumed;
    o.next = s.consumed;
    o.recorded.clear();
    o.over_budget = false;
    // The next generation (the first: the initial population) on copies; it is kept only if
    // every design it asked for is known.
    pagmo::algorithm algorithm = s.algorithm;
    std::optional<pagmo::population> population;
    if (!s.population) {
      population.emplace(pagmo::problem{StudyProblem{s.oracle}},
                         static_cast<pagmo::population::size_type>(spec.algorithm.population),
                         static_cast<unsigned>(spec.algorithm.seed));
    } else {
      population = algorithm.evolve(*s.population);
    }
    if (!o.recorded.empty()) {
      // A generation is handed out whole; part of one known means the caller asked early.
      if (!o.known.empty())
        throw std::logic_error("the stored evaluations end inside a generation");
      return {StudyStep::Kind::kEvaluate, std::move(o.recorded), ""};
    }
    if (o.over_budget) {
      // The last generation, cut by the budget: its evaluated designs end the study.
      const std::size_t used = std::min(o.next - s.consumed, o.known.size());
      offset += used;
      s.consumed += used;
      s.done = true;
      s.reason = "budget";
    } else if (o.next == s.consumed) {
      s.done = true;  // the algorithm asked for nothing: its stopping criteria hold
      s.reason = "converged";
    } else {
      offset += o.next - s.consumed;
      s.consumed = o.next;
      s.algorithm = std::move(algorithm);
      s.population = std::move(population);
    }
  }
  if (offset < fresh.size()) {
    throw std::logic_error("stored evaluations beyond the end of the study");
  }
  return {StudyStep::Kind::kDone, {}, s.reason};
}

StudyStep plan_study(const SweepSpec& spec, std::span<const DesignEvaluation> evaluations) {
  StudyPlanner planner(std::make_shared<const SweepSpec>(spec));
  return planner.next(evaluations);
}

std::optional<std::size_t> best_design(std::span<const DesignScore> scores) {
  std::optional<std::size_t> best;
  for (std::size_t i = 0; i < scores.size(); ++i) {
    if (scores[i].feasible && (!best || scores[i].objectives[0] < scores[*best].objectives[0])) {
      best = i;
    }
  }
  return best;
}

std::vector<std::size_t> pareto_front(std::span<const DesignScore> scores) {
  std::vector<std::size_t> front;
  const auto dominates = [](const std::vector<double>& a, const std::vector<double>& b) {
    bool better = false;
    for (std::size_t k = 0; k < a.size(); ++k) {
      if (a[k] > b[k]) return false;
      if (a[k] < b[k]) better = true;
    }
    return better;
  };
  for (std::size_t i = 0; i < scores.size(); ++i) {
    if (!scores[i].feasible) continue;
    bool dominated = false;
    for (std::size_t j = 0; j < scores.size() && !dominated; ++j) {
      if (j == i || !scores[j].feasible) continue;
      // A design evaluated again (NSGA-II keeps copies) is on the front once, as its first point.
      dominated = dominates(scores[j].objectives, scores[i].objectives) ||
                  (j < i && scores[j].objectives == scores[i].objectives);
    }
    if (!dominated) front.push_back(i);
  }
  return front;
}

json summarize_study(const SweepSpec& spec, std::span<const DesignEvaluation> evaluations) {
  std::vector<DesignScore> scores;
  scores.reserve(evaluations.size());
  std::int64_t feasible = 0;
  for (const DesignEvaluation& e : evaluations) {
    scores.push_back(score_design(spec, e));
    feasible += scores.back().feasible ? 1 : 0;
  }
  json result = {
      {"algorithm", algorithm_name(spec.algorithm.name)},
      {"objectives", spec.objectives},
      {"evaluations", evaluations.size()},
      {"simulations", static_cast<std::int64_t>(evaluations.size()) * spec.simulations_per_point()},
      {"feasible", feasible}};
  if (spec.objectives.size() == 1) {
    const std::optional<std::size_t> best = best_design(scores);
    result["best"] =
        best ? design_json(spec, *best, evaluations[*best], scores[*best]) : json(nullptr);
  } else {
    json front = json::array();
    for (const std::size_t i : pareto_front(scores)) {
      front.push_back(design_json(spec, i, evaluations[i], scores[i]));
    }
    result["pareto"] = front;
  }
  return result;
}

std::vector<ConvergencePoint> study_convergence(const SweepSpec& spec,
                                                std::span<const DesignEvaluation> evaluations) {
  std::vector<DesignScore> scores;
  for (const DesignEvaluation& e : evaluations) scores.push_back(score_design(spec, e));
  const std::size_t m = spec.objectives.size();
  // Scale of each objective over every feasible design, so the hypervolume is comparable
  // across the run.
  std::vector<double> lo(m, std::numeric_limits<double>::infinity());
  std::vector<double> hi(m, -std::numeric_limits<double>::infinity());
  for (const DesignScore& s : scores) {
    if (!s.feasible) continue;
    for (std::size_t k = 0; k < m; ++k) {
      lo[k] = std::min(lo[k], s.objectives[k]);
      hi[k] = std::max(hi[k], s.objectives[k]);
    }
  }
  const auto batch = static_cast<std::size_t>(spec.algorithm.population);
  const std::int64_t per = spec.simulations_per_point();
  std::vector<ConvergencePoint> out;
  std::optional<double> best;
  std::vector<pagmo::vector_double> feasible;
  for (std::size_t i = 0; i < scores.size(); ++i) {
    if (scores[i].feasible) {
      if (m == 1) {
        best = best ? std::min(*best, scores[i].objectives[0]) : scores[i].objectives[0];
      } else {
        pagmo::vector_double f(m);
        for (std::size_t k = 0; k < m; ++k) {
          f[k] = hi[k] > lo[k] ? (scores[i].objectives[k] - lo[k]) / (hi[k] - lo[k]) : 0.0;
        }
        feasible.push_back(std::move(f));
      }
    }
    if ((i + 1) % batch != 0 && i + 1 != scores.size()) continue;
    ConvergencePoint p;
    p.simulations = static_cast<std::int64_t>(i + 1) * per;
    if (m == 1) {
      p.value = best;
    } else if (!feasible.empty()) {
      p.value = pagmo::hypervolume(feasible, false).compute(pagmo::vector_double(m, 1.1));
    }
    out.push_back(p);
  }
  return out;
}

}  // namespace smcsim::server
