// The sweep-spec parser on arbitrary bytes: a parsed sweep or a typed error (ApiError 400/422),
// never a crash or another exception. A sweep that parses expands into exactly
// total_points() points (grid, random), and its stored form parses back to the same points; a
// study (optimize) stays within its budget and its stored form parses back to the same study.
#include <cstddef>
#include <cstdint>
#include <string>

#include "api/problem.hpp"
#include "sweeps/sweep_spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smcsim::server;
  const std::string text(reinterpret_cast<const char*>(data), size);
  SweepSpec spec;
  try {
    spec = parse_sweep_spec_text(text);
  } catch (const ApiError& e) {
    if (e.status() != 400 && e.status() != 422) __builtin_trap();
    return 0;
  }
  if (spec.mode == SweepMode::kOptimize) {
    // A study plans its points as it runs: its designs are bounded by the budget, and its
    // stored form parses back to the same study.
    if (spec.total_points() < 1 || spec.budget > kMaxStudyBudget) __builtin_trap();
    if (spec.total_points() * spec.simulations_per_point() > spec.budget) __builtin_trap();
    if (!expand_points(spec).empty()) __builtin_trap();
    if (parse_sweep_spec_text(spec.request, false).request != spec.request) __builtin_trap();
    return 0;
  }
  if (spec.total_points() < 1 || spec.total_points() > kMaxSweepPoints) __builtin_trap();
  const auto points = expand_points(spec);
  if (spec.mode != SweepMode::kSearch &&
      static_cast<std::int64_t>(points.size()) != spec.total_points()) {
    __builtin_trap();
  }
  if (expand_points(parse_sweep_spec_text(spec.request, false)) != points) __builtin_trap();
  return 0;
}
