// The job-spec parser and validator on arbitrary bytes: every input is answered with a
// parsed spec or a typed error (ApiError 400/422, InputError), never a crash, a hang or
// another exception type. A spec that parses must resolve or fail typed, and its resolved
// JSON must parse back to the same spec.
#include <cstddef>
#include <cstdint>
#include <string>

#include "api/problem.hpp"
#include "jobs/job_spec.hpp"
#include "smcsim/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smcsim::server;
  const std::string text(reinterpret_cast<const char*>(data), size);
  JobSpec spec;
  try {
    spec = parse_job_spec_text(text);
  } catch (const ApiError& e) {
    if (e.status() != 400 && e.status() != 422) __builtin_trap();
    return 0;
  }
  try {
    resolve(spec);
  } catch (const smcsim::InputError&) {
    return 0;
  }
  const nlohmann::json resolved = to_json(spec);
  JobSpec again = parse_job_spec(resolved);
  resolve(again);
  if (to_json(again) != resolved) __builtin_trap();
  return 0;
}
