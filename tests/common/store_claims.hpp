#pragma once
// Claiming in store tests: the store's queue hands out the oldest queued job, so a test names
// the job it expects next.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "store/store.hpp"

namespace smcsim::testing {

/// Claims the next queued job alone (started_at "t"), which must be `expected_id`; returns its
/// attempt (0, and a test failure, when it is another job or none).
inline std::int64_t claim_next(server::Store& store, const std::string& expected_id) {
  const std::vector<server::JobClaim> got = store.claim_jobs("t", 1);
  if (got.size() != 1 || got.front().id != expected_id) {
    ADD_FAILURE() << "the next queued job is not " << expected_id;
    return 0;
  }
  return got.front().attempt;
}

}  // namespace smcsim::testing
