#pragma once
// The four control laws with their default gains, as a GoogleTest parameter set with readable
// names: INSTANTIATE_TEST_SUITE_P(Controllers, Suite, kAllControllers, controller_name).
#include <gtest/gtest.h>

#include <string>

#include "smcsim/controllers.hpp"

namespace smcsim::testing {

inline const auto kAllControllers =
    ::testing::Values(Controller{UnitVector{}}, Controller{Componentwise{}},
                      Controller{SuperTwisting{}}, Controller{ComputedTorque{}});

inline std::string controller_name(const ::testing::TestParamInfo<Controller>& param) {
  static constexpr const char* kNames[] = {"UnitVector", "Componentwise", "SuperTwisting",
                                           "ComputedTorque"};
  return kNames[param.param.index()];
}

}  // namespace smcsim::testing
