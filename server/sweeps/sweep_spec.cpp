#include "sweeps/sweep_spec.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "api/problem.hpp"
#include "jobs/strict_json.hpp"
#include "smcsim/errors.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

// The ordered body's values, named as the job spec's errors name them (error paths only).
std::string type_name(const ordered_json& v) {
  return json_type_name(json::parse(v.dump()));
}

[[noreturn]] void shape_error(const std::string& path, const std::string& message) {
  throw ApiError(400, "Invalid request body", path + ": " + message, {{path, message}});
}

[[noreturn]] void value_error(const std::string& path, const std::string& message) {
  throw ApiError(422, "", path + ": " + message, {{path, message}});
}

void allow_only(const ordered_json& object, const std::string& path,
                std::initializer_list<std::string_view> allowed) {
  for (const auto& [key, unused] : object.items()) {
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    std::string list;
    for (const std::string_view a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
    shape_error(path + "/" + pointer_token(key),
                "unknown field '" + key + "' (allowed: " + list + ")");
  }
}

double number_at(const ordered_json& object, const char* key, const std::string& path) {
  const auto it = object.find(key);
  if (it == object.end()) shape_error(path, "is required");
  if (!it->is_number()) shape_error(path, "must be a number, got " + type_name(*it));
  return it->get<double>();
}

std::int64_t integer_at(const ordered_json& object, const char* key, const std::string& path,
                        std::int64_t lo, std::int64_t hi) {
  const double v = number_at(object, key, path);
  if (v != std::floor(v)) shape_error(path, "must be an integer, got " + object.at(key).dump());
  if (v < static_cast<double>(lo) || v > static_cast<double>(hi)) {
    value_error(path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                          "], got " + object.at(key).dump());
  }
  return static_cast<std::int64_t>(v);
}

// The numbers of [x, y] or of [[x0, x1], [y0, y1]]: a pair of scalars or of equal vectors.
bool read_pair(const ordered_json& v, const std::string& path, std::vector<double>& a,
               std::vector<double>& b) {
  if (!v.is_array() || v.size() != 2) {
    shape_error(path, "must be an array of 2 numbers or of 2 arrays of numbers");
  }
  const auto numbers = [&](const ordered_json& x, const std::string& p) {
    std::vector<double> out;
    if (x.is_number()) return std::vector<double>{x.get<double>()};
    if (!x.is_array() || x.empty()) shape_error(p, "must be a number or an array of numbers");
    for (std::size_t i = 0; i < x.size(); ++i) {
      if (!x[i].is_number()) shape_error(p + "/" + std::to_string(i), "must be a number");
      out.push_back(x[i].get<double>());
    }
    return out;
  };
  a = numbers(v[0], path + "/0");
  b = numbers(v[1], path + "/1");
  const bool vector = v[0].is_array();
  if (vector != v[1].is_array()) shape_error(path, "both entries must be numbers, or both arrays");
  if (a.size() != b.size()) value_error(path, "both arrays must have the same length");
  return vector;
}

// Which metric values a sweep can use; the same names as a job's "metrics".
const std::vector<std::string> kMetricNames = [] {
  std::vector<std::string> names;
  const json metrics = to_json(smcsim::Metrics{});
  for (const auto& [key, unused] : metrics.items()) names.push_back(key);
  return names;
}();

// SplitMix64: tiny, fast and specified bit for bit, unlike std::normal_distribution, whose
// output differs between standard libraries. The seed alone fixes every draw.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform01() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double normal() {
    // Box-Muller with 1 - u in (0, 1] so the logarithm is finite.
    const double u1 = 1.0 - uniform01();
    const double u2 = uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::uint64_t state_;
};

json::json_pointer pointer_of(const ordered_json& value, const std::string& path,
                              const json& full) {
  if (!value.is_string()) shape_error(path, "must be a JSON Pointer string");
  const std::string text = value.get<std::string>();
  json::json_pointer pointer;
  try {
    pointer = json::json_pointer(text);
  } catch (const json::exception&) {
    value_error(path, "'" + text + "' is not a JSON Pointer (RFC 6901: '/controller/tau0')");
  }
  if (text.empty() || text == "/name" || !full.contains(pointer)) {
    value_error(path, "'" + text +
                          "' does not name a field of the job spec (see GET /v1/schemas/job; "
                          "e.g. /controller/tau0, /plant/payload, /controller/c/0)");
  }
  return pointer;
}

std::string format_value(const json& v) {
  return v.dump(-1, ' ', false, json::error_handler_t::replace);
}

// The `draw` object of random mode and of a study's robust samples: JSON Pointer ->
// {"uniform": [a, b]}, {"normal": [mean, sd]} or {"integers": [lo, hi]}.
constexpr const char* kDistributions =
    "must be {\"uniform\": [a, b]}, {\"normal\": [mean, sd]} or {\"integers\": [lo, hi]}";
// Integers a draw can give exactly, as doubles and as JSON numbers: |n| <= 2^53.
constexpr double kMaxDrawnInteger = 9007199254740992.0;

void parse_draws(const ordered_json& body, const std::string& path, const json& full,
                 std::vector<SweepParameter>& parameters, std::vector<Draw>& draws) {
  const auto draw = body.find("draw");
  if (draw == body.end() || !draw->is_object() || draw->empty()) {
    shape_error(path, "must be an object of at least one JSON Pointer -> distribution");
  }
  for (const auto& [key, dist] : draw->items()) {
    const std::string at = path + "/" + pointer_token(key);
    pointer_of(ordered_json(key), at, full);
    if (!dist.is_object() || dist.size() != 1) shape_error(at, kDistributions);
    Draw d;
    if (dist.contains("uniform")) {
      d.kind = Draw::Kind::kUniform;
      d.vector = read_pair(dist["uniform"], at + "/uniform", d.a, d.b);
      for (std::size_t i = 0; i < d.a.size(); ++i) {
        if (!(d.a[i] <= d.b[i])) value_error(at + "/uniform", "needs a <= b");
      }
    } else if (dist.contains("normal")) {
      d.kind = Draw::Kind::kNormal;
      d.vector = read_pair(dist["normal"], at + "/normal", d.a, d.b);
      for (const double sd : d.b) {
        if (!(sd >= 0.0)) value_error(at + "/normal", "needs a standard deviation >= 0");
      }
    } else if (dist.contains("integers")) {
      d.kind = Draw::Kind::kIntegers;
      d.vector = read_pair(dist["integers"], at + "/integers", d.a, d.b);
      for (std::size_t i = 0; i < d.a.size(); ++i) {
        for (const double v : {d.a[i], d.b[i]}) {
          if (v != std::floor(v) || std::abs(v) > kMaxDrawnInteger) {
            value_error(at + "/integers", "needs integers of at most 2^53 in magnitude, got " +
                                              format_value(json(v)));
          }
        }
        if (!(d.a[i] <= d.b[i])) value_error(at + "/integers", "needs lo <= hi");
      }
    } else {
      shape_error(at, kDistributions);
    }
    parameters.push_back({key});
    draws.push_back(d);
  }
}

// `samples` seeded draws, each an array with one value per draw.
std::vector<json> draw_values(const std::vector<Draw>& draws, std::int64_t samples,
                              std::uint64_t seed) {
  Rng rng(seed);
  std::vector<json> points;
  points.reserve(static_cast<std::size_t>(samples));
  for (std::int64_t n = 0; n < samples; ++n) {
    json values = json::array();
    for (const Draw& d : draws) {
      json drawn = json::array();
      for (std::size_t i = 0; i < d.a.size(); ++i) {
        switch (d.kind) {
          case Draw::Kind::kUniform:
            drawn.push_back(d.a[i] + (d.b[i] - d.a[i]) * rng.uniform01());
            break;
          case Draw::Kind::kNormal:
            drawn.push_back(d.a[i] + d.b[i] * rng.normal());
            break;
          case Draw::Kind::kIntegers: {
            // lo + floor(u (hi - lo + 1)), u in [0, 1); clamped, since the product can round up
            // to hi + 1 when the span nears 2^53. An integer JSON number, as a seed needs.
            const double span = d.b[i] - d.a[i] + 1.0;
            const double k = std::min(d.b[i], d.a[i] + std::floor(rng.uniform01() * span));
            drawn.push_back(static_cast<std::int64_t>(k));
            break;
          }
        }
      }
      values.push_back(d.vector ? drawn : drawn[0]);
    }
    points.push_back(std::move(values));
  }
  return points;
}

// Whether the field at pointer `a` lies within the one at `b` (or is it).
bool inside(const std::string& a, const std::string& b) {
  return a == b || a.rfind(b + "/", 0) == 0;
}

// A grid's or a draw's pointers, none within another: {"/controller/tau0", "/controller"} would
// set tau0 twice, and report for each point a value that is not the one run.
void refuse_overlaps(const std::vector<SweepParameter>& parameters, const std::string& section) {
  for (std::size_t j = 1; j < parameters.size(); ++j) {
    for (std::size_t i = 0; i < j; ++i) {
      const std::string& a = parameters[i].pointer;
      const std::string& b = parameters[j].pointer;
      if (inside(a, b) || inside(b, a)) {
        value_error(section + "/" + pointer_token(b),
                    "'" + b + "' overlaps '" + a +
                        "': a field would be set twice, and the value reported for a point "
                        "would not be the one it ran with");
      }
    }
  }
}

// A metric name at `path` (objectives, constraints).
std::string metric_at(const ordered_json& object, const std::string& path) {
  const auto it = object.find("metric");
  if (it == object.end()) shape_error(path + "/metric", "is required");
  if (!it->is_string() || !is_metric(it->get<std::string>())) {
    shape_error(path + "/metric", "must be one of " + metric_list() + ", got " + it->dump());
  }
  return it->get<std::string>();
}

// Optimize mode's fields (everything but name, base and mode), into `spec` and `request`.
void parse_study(const ordered_json& body, const json& full, SweepSpec& spec,
                 ordered_json& request, bool new_spec) {
  const auto vary = body.find("vary");
  if (vary == body.end() || !vary->is_object() || vary->empty()) {
    shape_error("/vary", "must be an object of at least one JSON Pointer -> {from, to, scale}");
  }
  ordered_json vary_out = ordered_json::object();
  for (const auto& [key, box] : vary->items()) {
    const std::string path = "/vary/" + pointer_token(key);
    const json::json_pointer pointer = pointer_of(ordered_json(key), path, full);
    if (!full.at(pointer).is_number()) {
      value_error(path, "'" + key +
                            "' is not a number in the job spec; optimize varies numbers "
                            "(name one component, e.g. /controller/c/0)");
    }
    if (!box.is_object()) shape_error(path, "must be {\"from\": lo, \"to\": hi, \"scale\": ...}");
    allow_only(box, path, {"from", "to", "scale"});
    const double from = number_at(box, "from", path + "/from");
    const double to = number_at(box, "to", path + "/to");
    const auto scale_it = box.find("scale");
    if (scale_it != box.end() && !scale_it->is_string()) {
      shape_error(path + "/scale", "must be linear or log, got " + type_name(*scale_it));
    }
    const std::string scale = scale_it == box.end() ? "linear" : scale_it->get<std::string>();
    if (scale != "linear" && scale != "log") {
      shape_error(path + "/scale", "must be linear or log, got '" + scale + "'");
    }
    if (!(from < to)) value_error(path, "needs from < to");
    if (scale == "log" && !(from > 0.0)) value_error(path, "a log scale needs from > 0");
    spec.parameters.push_back({key, scale == "log"});
    spec.from.push_back(from);
    spec.to.push_back(to);
    vary_out[key] = {{"from", from}, {"to", to}, {"scale", scale}};
  }
  request["vary"] = vary_out;

  const auto objectives = body.find("objectives");
  if (objectives == body.end() || !objectives->is_array() || objectives->empty() ||
      objectives->size() > 3) {
    shape_error("/objectives", "must be an array of 1 to 3 {\"metric\": name} (minimised)");
  }
  ordered_json objectives_out = ordered_json::array();
  for (std::size_t i = 0; i < objectives->size(); ++i) {
    const std::string path = "/objectives/" + std::to_string(i);
    const ordered_json& o = (*objectives)[i];
    if (!o.is_object()) shape_error(path, "must be {\"metric\": name}");
    allow_only(o, path, {"metric"});
    const std::string metric = metric_at(o, path);
    if (std::find(spec.objectives.begin(), spec.objectives.end(), metric) !=
        spec.objectives.end()) {
      value_error(path + "/metric", "'" + metric + "' is already an objective");
    }
    spec.objectives.push_back(metric);
    objectives_out.push_back({{"metric", metric}});
  }
  request["objectives"] = objectives_out;

  ordered_json constraints_out = ordered_json::array();
  if (const auto constraints = body.find("constraints"); constraints != body.end()) {
    if (!constraints->is_array()) {
      shape_error("/constraints", "must be an array of {\"metric\", \"min\" and/or \"max\"}");
    }
    for (std::size_t i = 0; i < constraints->size(); ++i) {
      const std::string path = "/constraints/" + std::to_string(i);
      const ordered_json& c = (*constraints)[i];
      if (!c.is_object()) shape_error(path, "must be {\"metric\", \"min\" and/or \"max\"}");
      allow_only(c, path, {"metric", "min", "max"});
      StudyConstraint constraint{metric_at(c, path), std::nullopt, std::nullopt};
      ordered_json out = {{"metric", constraint.metric}};
      if (c.contains("min")) out["min"] = *(constraint.min = number_at(c, "min", path + "/min"));
      if (c.contains("max")) out["max"] = *(constraint.max = number_at(c, "max", path + "/max"));
      if (!constraint.min && !constraint.max) shape_error(path, "needs min, max or both");
      if (constraint.min && constraint.max && !(*constraint.min <= *constraint.max)) {
        value_error(path, "needs min <= max");
      }
      spec.constraints.push_back(constraint);
      constraints_out.push_back(out);
    }
  }
  request["constraints"] = constraints_out;

  request["robust"] = nullptr;
  if (const auto robust = body.find("robust"); robust != body.end() && !robust->is_null()) {
    if (!robust->is_object()) shape_error("/robust", "must be {samples, seed, draw, aggregate}");
    allow_only(*robust, "/robust", {"samples", "seed", "draw", "aggregate"});
    RobustSpec r;
    r.samples = integer_at(*robust, "samples", "/robust/samples", 1, 1000);
    if (robust->contains("seed")) {
      r.seed = static_cast<std::uint64_t>(
          integer_at(*robust, "seed", "/robust/seed", 0, (std::int64_t{1} << 53)));
    }
    parse_draws(*robust, "/robust/draw", full, r.parameters, r.draws);
    if (new_spec) refuse_overlaps(r.parameters, "/robust/draw");
    for (const SweepParameter& d : r.parameters) {
      for (const SweepParameter& v : spec.parameters) {
        if (inside(d.pointer, v.pointer) || inside(v.pointer, d.pointer)) {
          value_error("/robust/draw/" + pointer_token(d.pointer),
                      "'" + d.pointer + "' overlaps the varied '" + v.pointer +
                          "': a field is either designed or drawn");
        }
      }
    }
    const auto aggregate = robust->find("aggregate");
    const std::string name = aggregate == robust->end()
                                 ? "max"
                                 : (aggregate->is_string() ? aggregate->get<std::string>() : "");
    if (name == "max") {
      r.aggregate = Aggregate::kMax;
    } else if (name == "mean") {
      r.aggregate = Aggregate::kMean;
    } else if (name == "p90") {
      r.aggregate = Aggregate::kP90;
    } else {
      shape_error("/robust/aggregate", "must be max, mean or p90, got " + aggregate->dump());
    }
    request["robust"] = {
        {"samples", r.samples}, {"seed", r.seed}, {"draw", (*robust)["draw"]}, {"aggregate", name}};
    spec.robust = std::move(r);
  }

  AlgorithmSpec& a = spec.algorithm;
  std::string name = "auto";
  if (const auto algorithm = body.find("algorithm"); algorithm != body.end()) {
    if (!algorithm->is_object()) shape_error("/algorithm", "must be {name, population, seed}");
    allow_only(*algorithm, "/algorithm", {"name", "population", "seed"});
    if (const auto n = algorithm->find("name"); n != algorithm->end()) {
      name = n->is_string() ? n->get<std::string>() : "";
      if (name != "auto" && name != "cmaes" && name != "pso" && name != "nsga2") {
        shape_error("/algorithm/name", "must be auto, cmaes, pso or nsga2, got " + n->dump());
      }
    }
    if (algorithm->contains("population")) {
      a.population = integer_at(*algorithm, "population", "/algorithm/population", 2, 1000);
    }
    if (algorithm->contains("seed")) {
      a.seed = static_cast<std::uint64_t>(
          integer_at(*algorithm, "seed", "/algorithm/seed", 0, 4294967295LL));
    }
  }
  const bool single = spec.objectives.size() == 1;
  if (name == "auto") name = single ? "cmaes" : "nsga2";
  a.name = name == "cmaes" ? AlgorithmSpec::Name::kCmaes
           : name == "pso" ? AlgorithmSpec::Name::kPso
                           : AlgorithmSpec::Name::kNsga2;
  if (a.name == AlgorithmSpec::Name::kNsga2 && single) {
    value_error("/algorithm/name",
                "nsga2 is multi-objective: give 2 or 3 objectives, or use cmaes or pso");
  }
  if (a.name != AlgorithmSpec::Name::kNsga2 && !single) {
    value_error("/algorithm/name", name + " minimises one objective; " +
                                       std::to_string(spec.objectives.size()) +
                                       " objectives need nsga2 (or auto)");
  }
  if (a.name == AlgorithmSpec::Name::kCmaes && a.population < 5) {
    value_error("/algorithm/population",
                "cmaes needs a population of at least 5, got " + std::to_string(a.population));
  }
  if (a.name == AlgorithmSpec::Name::kNsga2 && (a.population < 8 || a.population % 4 != 0)) {
    value_error("/algorithm/population",
                "nsga2 needs a population that is a multiple of 4 and at least 8, got " +
                    std::to_string(a.population));
  }
  request["algorithm"] = {{"name", name}, {"population", a.population}, {"seed", a.seed}};

  spec.budget = integer_at(body, "budget", "/budget", 1, kMaxStudyBudget);
  const std::int64_t generation = a.population * spec.simulations_per_point();
  if (spec.budget < generation) {
    value_error("/budget", "a budget of " + std::to_string(spec.budget) +
                               " simulations does not cover one generation: population " +
                               std::to_string(a.population) + " x " +
                               std::to_string(spec.simulations_per_point()) +
                               " samples = " + std::to_string(generation));
  }
  request["budget"] = spec.budget;
}

}  // namespace

const char* mode_name(SweepMode mode) {
  switch (mode) {
    case SweepMode::kGrid:
      return "grid";
    case SweepMode::kRandom:
      return "random";
    case SweepMode::kSearch:
      return "search";
    case SweepMode::kOptimize:
      return "optimize";
  }
  return "grid";
}

const char* aggregate_name(Aggregate aggregate) {
  switch (aggregate) {
    case Aggregate::kMax:
      return "max";
    case Aggregate::kMean:
      return "mean";
    case Aggregate::kP90:
      return "p90";
  }
  return "max";
}

const char* algorithm_name(AlgorithmSpec::Name name) {
  switch (name) {
    case AlgorithmSpec::Name::kCmaes:
      return "cmaes";
    case AlgorithmSpec::Name::kPso:
      return "pso";
    case AlgorithmSpec::Name::kNsga2:
      return "nsga2";
  }
  return "cmaes";
}

std::int64_t SweepSpec::simulations_per_point() const {
  return robust ? robust->samples : 1;
}

const std::vector<std::string>& metric_names() {
  return kMetricNames;
}

bool is_metric(const std::string& name) {
  return std::find(kMetricNames.begin(), kMetricNames.end(), name) != kMetricNames.end();
}

std::string metric_list() {
  std::string list;
  for (const std::string& m : kMetricNames) list += (list.empty() ? "" : ", ") + m;
  return list;
}

std::int64_t SweepSpec::total_points() const {
  switch (mode) {
    case SweepMode::kGrid: {
      std::int64_t n = 1;
      for (const auto& values : grid_values) n *= static_cast<std::int64_t>(values.size());
      return n;
    }
    case SweepMode::kRandom:
      return samples;
    case SweepMode::kSearch: {
      double steps = 0.0;
      if (lo > 0.0) {
        steps = std::log2(std::log(hi / lo) / std::log1p(tolerance));
      } else {
        steps = std::log2((hi - lo) / (tolerance * std::max(std::abs(lo), std::abs(hi))));
      }
      return 2 + std::clamp<std::int64_t>(static_cast<std::int64_t>(std::ceil(steps)), 0,
                                          kMaxSearchSteps);
    }
    case SweepMode::kOptimize:
      return budget / simulations_per_point();
  }
  return 0;
}

SweepSpec parse_sweep_spec_text(const std::string& text, bool validate_points) {
  ordered_json body;
  try {
    body = parse_without_duplicate_keys<ordered_json>(text);
  } catch (const DuplicateKey& e) {
    throw ApiError(400, "Invalid request body", std::string(e.what()) + " (at " + e.pointer() + ")",
                   {{e.pointer(), e.what()}});
  } catch (const ordered_json::exception& e) {
    throw ApiError(400, "Malformed JSON", std::string("the body is not valid JSON: ") + e.what());
  }
  if (!body.is_object()) shape_error("", "the body must be a JSON object");
  SweepSpec spec;
  ordered_json request = ordered_json::object();

  const auto mode_it = body.find("mode");
  if (mode_it == body.end()) shape_error("/mode", "is required: grid, random, search or optimize");
  const std::string mode = mode_it->is_string() ? mode_it->get<std::string>() : "";
  if (mode == "grid") {
    spec.mode = SweepMode::kGrid;
    allow_only(body, "", {"name", "base", "mode", "vary"});
  } else if (mode == "random") {
    spec.mode = SweepMode::kRandom;
    allow_only(body, "", {"name", "base", "mode", "samples", "seed", "draw"});
  } else if (mode == "search") {
    spec.mode = SweepMode::kSearch;
    allow_only(body, "",
               {"name", "base", "mode", "param", "range", "metric", "target", "tolerance"});
  } else if (mode == "optimize") {
    spec.mode = SweepMode::kOptimize;
    allow_only(body, "",
               {"name", "base", "mode", "vary", "objectives", "constraints", "robust", "algorithm",
                "budget"});
  } else {
    shape_error("/mode", "must be one of grid, random, search, optimize, got " + mode_it->dump());
  }

  if (const auto it = body.find("name"); it != body.end() && !it->is_null()) {
    if (!it->is_string()) shape_error("/name", "must be a string or null");
    if (const std::optional<std::string> problem =
            name_problem(it->get_ref<const std::string&>(), validate_points)) {
      shape_error("/name", *problem);
    }
    spec.name = it->get<std::string>();
  }
  request["name"] = spec.name ? ordered_json(*spec.name) : ordered_json(nullptr);

  // The base job: its own errors point into /base.
  const ordered_json base_body = body.value("base", ordered_json::object());
  if (!base_body.is_object()) shape_error("/base", "must be a job spec object");
  json base_json = json::parse(base_body.dump());
  base_json.erase("name");
  JobSpec base;
  try {
    base = parse_job_spec(base_json);
  } catch (const ApiError& e) {
    std::vector<FieldError> errors = e.errors();
    for (FieldError& f : errors) f.path = "/base" + f.path;
    throw ApiError(e.status(), e.title(), std::string("base: ") + e.what(), errors);
  }
  json full = to_json(base);
  spec.base = full;
  spec.base.erase("name");
  if (!base_json.contains(json::json_pointer("/simulation/duration"))) {
    spec.base["simulation"].erase("duration");
  }
  try {
    resolve(base);
  } catch (const InputError& e) {
    throw ApiError(422, "", std::string("base: ") + e.what(), {{"/base" + e.path(), e.what()}});
  }
  // initial_state filled, the optional sections written out: every pointer a point may set
  // exists here.
  full = to_json(base, IdealSections::kWritten);
  request["base"] = ordered_json::parse(spec.base.dump());
  request["mode"] = mode;

  if (spec.mode == SweepMode::kGrid) {
    const auto vary = body.find("vary");
    if (vary == body.end() || !vary->is_object() || vary->empty()) {
      shape_error("/vary", "must be an object of at least one JSON Pointer -> values");
    }
    ordered_json vary_out = ordered_json::object();
    std::int64_t count = 1;
    for (const auto& [key, axis] : vary->items()) {
      const std::string path = "/vary/" + pointer_token(key);
      pointer_of(ordered_json(key), path, full);
      SweepParameter p{key};
      std::vector<json> values;
      if (axis.is_array()) {
        if (axis.empty()) shape_error(path, "must list at least one value");
        if (static_cast<std::int64_t>(axis.size()) > kMaxSweepPoints) {
          value_error(path, "must list at most " + std::to_string(kMaxSweepPoints) + " values");
        }
        for (const auto& v : axis) values.push_back(json::parse(v.dump()));
      } else if (axis.is_object()) {
        allow_only(axis, path, {"from", "to", "steps", "scale"});
        const double from = number_at(axis, "from", path + "/from");
        const double to = number_at(axis, "to", path + "/to");
        const std::int64_t steps = integer_at(axis, "steps", path + "/steps", 1, kMaxSweepPoints);
        const auto scale_it = axis.find("scale");
        if (scale_it != axis.end() && !scale_it->is_string()) {
          shape_error(path + "/scale", "must be linear or log, got " + type_name(*scale_it));
        }
        const std::string scale = scale_it == axis.end() ? "linear" : scale_it->get<std::string>();
        if (scale != "linear" && scale != "log") {
          shape_error(path + "/scale", "must be linear or log, got '" + scale + "'");
        }
        p.log_scale = scale == "log";
        if (p.log_scale && !(from > 0.0 && to > 0.0)) {
          value_error(path, "a log scale needs from > 0 and to > 0");
        }
        for (std::int64_t i = 0; i < steps; ++i) {
          const double f =
              steps == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(steps - 1);
          // The ends are exact, not the result of a rounding power.
          double v = p.log_scale ? from * std::pow(to / from, f) : from + (to - from) * f;
          if (i == steps - 1) v = to;
          if (i == 0) v = from;
          values.push_back(v);
        }
      } else {
        shape_error(path, "must be an array of values or {from, to, steps, scale}");
      }
      // An overflow-safe product: stop counting once above the limit.
      count = count > kMaxSweepPoints ? count : count * static_cast<std::int64_t>(values.size());
      vary_out[key] = axis;
      spec.parameters.push_back(p);
      spec.grid_values.push_back(std::move(values));
    }
    if (count > kMaxSweepPoints) {
      value_error("/vary", "the grid has " + std::to_string(count) +
                               (count > kMaxSweepPoints ? " or more" : "") +
                               " points, above the limit of " + std::to_string(kMaxSweepPoints));
    }
    // On a POST only: a sweep stored by an older version is read as it was accepted.
    if (validate_points) refuse_overlaps(spec.parameters, "/vary");
    request["vary"] = vary_out;
  } else if (spec.mode == SweepMode::kRandom) {
    spec.samples = integer_at(body, "samples", "/samples", 1, kMaxSweepPoints);
    if (body.contains("seed")) {
      spec.seed =
          static_cast<std::uint64_t>(integer_at(body, "seed", "/seed", 0, (std::int64_t{1} << 53)));
    }
    parse_draws(body, "/draw", full, spec.parameters, spec.draws);
    if (validate_points) refuse_overlaps(spec.parameters, "/draw");
    request["samples"] = spec.samples;
    request["seed"] = spec.seed;
    request["draw"] = body["draw"];
  } else if (spec.mode == SweepMode::kOptimize) {
    parse_study(body, full, spec, request, validate_points);
  } else {
    const auto param = body.find("param");
    if (param == body.end()) shape_error("/param", "is required (a JSON Pointer)");
    const json::json_pointer pointer = pointer_of(*param, "/param", full);
    if (!full.at(pointer).is_number()) {
      value_error("/param", "'" + param->get<std::string>() +
                                "' is not a number in the job spec; search varies one number");
    }
    spec.parameters.push_back({param->get<std::string>()});
    const auto range = body.find("range");
    if (range == body.end() || !range->is_array() || range->size() != 2 ||
        !(*range)[0].is_number() || !(*range)[1].is_number()) {
      shape_error("/range", "must be [lo, hi], two numbers");
    }
    spec.lo = (*range)[0].get<double>();
    spec.hi = (*range)[1].get<double>();
    if (!(spec.lo < spec.hi)) value_error("/range", "needs lo < hi");
    const auto metric = body.find("metric");
    if (metric == body.end() || !metric->is_string() || !is_metric(metric->get<std::string>())) {
      shape_error("/metric", "must be one of " + metric_list());
    }
    spec.metric = metric->get<std::string>();
    spec.target = number_at(body, "target", "/target");
    if (body.contains("tolerance")) spec.tolerance = number_at(body, "tolerance", "/tolerance");
    if (!(spec.tolerance > 0.0 && spec.tolerance < 1.0)) {
      value_error("/tolerance", "must be in (0, 1) (relative on the parameter)");
    }
    request["param"] = spec.parameters[0].pointer;
    request["range"] = {spec.lo, spec.hi};
    request["metric"] = spec.metric;
    request["target"] = spec.target;
    request["tolerance"] = spec.tolerance;
  }
  spec.request = request.dump(-1, ' ', false, ordered_json::error_handler_t::replace);

  // Every point is a job that must be valid before anything runs.
  if (!validate_points) return spec;
  if (spec.mode == SweepMode::kOptimize) {
    // The centre of the box, and each parameter at both ends with the others at the centre,
    // must be valid jobs (with every robust draw): a box no design can use is a 422 here, not
    // a study of failures.
    const std::size_t d = spec.parameters.size();
    std::vector<double> centre(d);
    for (std::size_t i = 0; i < d; ++i) {
      centre[i] = spec.parameters[i].log_scale ? std::sqrt(spec.from[i] * spec.to[i])
                                               : 0.5 * (spec.from[i] + spec.to[i]);
    }
    const std::vector<json> draws = robust_draws(spec);
    const auto check = [&](const std::vector<double>& design, std::size_t which) {
      try {
        design_jobs(spec, json(design), draws);
      } catch (const std::exception& e) {
        std::string where;
        for (std::size_t i = 0; i < d; ++i) {
          where += (i ? ", " : "") + spec.parameters[i].pointer + " = " + format_number(design[i]);
        }
        value_error("/vary/" + pointer_token(spec.parameters[which].pointer),
                    "the design " + where + " is not a valid job: " + e.what());
      }
    };
    check(centre, 0);
    for (std::size_t i = 0; i < d; ++i) {
      for (const double end : {spec.from[i], spec.to[i]}) {
        std::vector<double> design = centre;
        design[i] = end;
        check(design, i);
      }
    }
    return spec;
  }
  if (spec.mode == SweepMode::kSearch) {
    for (const double v : {spec.lo, spec.hi, 0.5 * (spec.lo + spec.hi)}) {
      try {
        point_job(spec, json::array({v}));
      } catch (const std::exception& e) {
        value_error("/range", "the value " + format_number(v) + " of " +
                                  spec.parameters[0].pointer + " is not a valid job: " + e.what());
      }
    }
  } else {
    const std::vector<json> points = expand_points(spec);
    const char* section = spec.mode == SweepMode::kGrid ? "/vary/" : "/draw/";
    // Names the varied parameter the job's error points into (the first when none matches).
    const auto reject = [&](std::size_t n, const std::string& field, const std::string& what) {
      std::size_t which = 0;
      for (std::size_t i = 0; i < spec.parameters.size(); ++i) {
        if (field.rfind(spec.parameters[i].pointer, 0) == 0) which = i;
      }
      value_error(section + pointer_token(spec.parameters[which].pointer),
                  "point " + std::to_string(n) + " sets " + spec.parameters[which].pointer + " = " +
                      format_value(points[n][which]) + ": " + what);
    };
    for (std::size_t n = 0; n < points.size(); ++n) {
      try {
        point_job(spec, points[n]);
      } catch (const ApiError& e) {
        reject(n, e.errors().empty() ? "" : e.errors().front().path, e.what());
      } catch (const InputError& e) {
        reject(n, e.path(), e.what());
      }
    }
  }
  return spec;
}

std::vector<json> expand_points(const SweepSpec& spec) {
  std::vector<json> points;
  if (spec.mode == SweepMode::kGrid) {
    const std::int64_t total = spec.total_points();
    points.reserve(static_cast<std::size_t>(total));
    std::vector<std::size_t> index(spec.grid_values.size(), 0);
    for (std::int64_t n = 0; n < total; ++n) {
      json values = json::array();
      for (std::size_t p = 0; p < index.size(); ++p)
        values.push_back(spec.grid_values[p][index[p]]);
      points.push_back(std::move(values));
      // Odometer: the last parameter varies fastest.
      for (std::size_t p = index.size(); p-- > 0;) {
        if (++index[p] < spec.grid_values[p].size()) break;
        index[p] = 0;
      }
    }
  } else if (spec.mode == SweepMode::kRandom) {
    points = draw_values(spec.draws, spec.samples, spec.seed);
  }
  return points;
}

// The base a point's values are written into: with the optional sections written out only when
// a pointer goes into one (their defaults would otherwise be parsed for every point, 3-5 % of a
// study's overhead over its bare simulations).
json point_base(const SweepSpec& spec) {
  const auto into_section = [](const std::vector<SweepParameter>& parameters) {
    for (const SweepParameter& p : parameters) {
      if (p.pointer.rfind("/actuator", 0) == 0 || p.pointer.rfind("/sensor", 0) == 0) return true;
    }
    return false;
  };
  const bool needed =
      into_section(spec.parameters) || (spec.robust && into_section(spec.robust->parameters));
  return needed ? with_every_section(spec.base) : spec.base;
}

JobSpec point_job(const SweepSpec& spec, const json& values) {
  json job = point_base(spec);
  for (std::size_t p = 0; p < spec.parameters.size(); ++p) {
    job[json::json_pointer(spec.parameters[p].pointer)] = values.at(p);
  }
  JobSpec parsed = parse_job_spec(job);
  resolve(parsed);
  return parsed;
}

std::vector<json> robust_draws(const SweepSpec& spec) {
  if (!spec.robust) return {};
  return draw_values(spec.robust->draws, spec.robust->samples, spec.robust->seed);
}

std::vector<JobSpec> design_jobs(const SweepSpec& spec, const json& values,
                                 const std::vector<json>& draws) {
  if (!spec.robust) return {point_job(spec, values)};
  json design = point_base(spec);
  for (std::size_t p = 0; p < spec.parameters.size(); ++p) {
    design[json::json_pointer(spec.parameters[p].pointer)] = values.at(p);
  }
  std::vector<JobSpec> jobs;
  jobs.reserve(draws.size());
  for (const json& drawn : draws) {
    json job = design;
    for (std::size_t p = 0; p < spec.robust->parameters.size(); ++p) {
      job[json::json_pointer(spec.robust->parameters[p].pointer)] = drawn.at(p);
    }
    JobSpec parsed = parse_job_spec(job);
    resolve(parsed);
    jobs.push_back(std::move(parsed));
  }
  return jobs;
}

SearchStep plan_search(const SweepSpec& spec, std::span<const SearchEvaluation> evaluations) {
  const auto meets = [&](const SearchEvaluation& e) {
    return e.metric && *e.metric <= spec.target;
  };
  const std::string& name = spec.parameters.at(0).pointer;
  // "/controller/tau0 = 200 gives rms_ee_error = 0.0123 (meets the target)"
  const auto shown = [&](const SearchEvaluation& e) {
    return name + " = " + format_number(e.value) + " gives " + spec.metric + " = " +
           (e.metric ? format_number(*e.metric) : std::string("nothing (the point failed)")) +
           (meets(e) ? " (meets the target)" : " (does not meet it)");
  };
  // Both ends first, hi then lo: a range that does not bracket the target is reported with
  // what each end showed, since that tells a range to widen from a metric that is not
  // monotone, for which no bisection works.
  if (evaluations.empty()) return {SearchStep::Kind::kEvaluate, spec.hi, 0.0, ""};
  if (evaluations.size() == 1) return {SearchStep::Kind::kEvaluate, spec.lo, 0.0, ""};
  const SearchEvaluation& high = evaluations[0];
  const SearchEvaluation& low = evaluations[1];
  const std::string target = spec.metric + " <= " + format_number(spec.target);
  const std::string ends = ": " + shown(low) + ", " + shown(high) + ". ";
  const std::string grid =
      "run a grid (mode \"grid\") over the range to see where " + spec.metric + " meets it";
  if (meets(high) && meets(low)) {
    return {SearchStep::Kind::kOutOfRange, spec.lo, 0.0,
            "both ends of the range meet the target " + target + ends +
                "Lower lo to where it is not met yet, or " + grid};
  }
  if (meets(low)) {
    return {SearchStep::Kind::kOutOfRange, spec.hi, 0.0,
            "the lower end of the range meets the target " + target +
                " and the upper end does not" + ends + spec.metric + " does not fall as " + name +
                " grows over the range (it is not monotone, or rises), so no bisection finds "
                "where it crosses the target: " +
                grid +
                "; a search needs an upper end that meets the target and a lower one "
                "that does not"};
  }
  const bool geometric = spec.lo > 0.0;
  const auto middle = [geometric](double a, double b) {
    return geometric ? std::sqrt(a * b) : 0.5 * (a + b);
  };
  if (!meets(high)) {
    // Neither end meets it. The middle of the range tells a metric that falls across it (a
    // larger hi may meet the target) from one that is lower inside than at both ends: not
    // monotone, as the error against tau0 is once chattering grows with it, and a lower hi is
    // the fix. One more simulation, on the way to a failure only.
    if (evaluations.size() == 2) {
      return {SearchStep::Kind::kEvaluate, middle(spec.lo, spec.hi), 0.0, ""};
    }
    const SearchEvaluation& mid = evaluations[2];
    const std::string seen = "neither end of the range meets the target " + target + ": " +
                             shown(low) + ", " + shown(high) + "; in the middle " + shown(mid) +
                             ". ";
    const bool ends_known = low.metric && high.metric;
    const bool dips = meets(mid) || (ends_known && mid.metric &&
                                     *mid.metric < std::min(*low.metric, *high.metric));
    if (dips) {
      return {SearchStep::Kind::kOutOfRange, spec.hi, 0.0,
              seen + spec.metric + " is lower inside the range than at its ends: it is not " +
                  "monotone, so no bisection over the whole range applies. Lower hi (to " +
                  format_number(mid.value) + (meets(mid) ? ", which meets the target" : "") +
                  ") and search again, or " + grid};
    }
    const bool falling = ends_known && *high.metric < *low.metric;
    const std::string advice =
        falling
            ? " falls from lo to hi: raise hi if it keeps falling, or " + grid +
                  " (it need not fall monotonically)"
            : " does not fall from lo to hi, so a larger hi is unlikely to help (it rises with " +
                  name + ", or is not monotone): " + grid;
    return {SearchStep::Kind::kOutOfRange, spec.hi, 0.0, seen + spec.metric + advice};
  }
  double a = spec.lo, b = spec.hi, metric_b = *evaluations[0].metric;
  for (std::size_t i = 2; i < evaluations.size(); ++i) {
    if (meets(evaluations[i])) {
      b = evaluations[i].value;
      metric_b = *evaluations[i].metric;
    } else {
      a = evaluations[i].value;
    }
  }
  const bool converged =
      geometric ? b <= a * (1.0 + spec.tolerance)
                : b - a <= spec.tolerance * std::max(std::abs(spec.lo), std::abs(spec.hi));
  if (converged || static_cast<int>(evaluations.size()) - 2 >= kMaxSearchSteps) {
    return {SearchStep::Kind::kFound, b, metric_b, ""};
  }
  return {SearchStep::Kind::kEvaluate, middle(a, b), 0.0, ""};
}

}  // namespace smcsim::server
