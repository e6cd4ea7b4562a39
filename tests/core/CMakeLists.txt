smcsim_add_suite(smcsim_core_tests
  SOURCES
    actuator_test.cpp
    arm_test.cpp
    bounds_test.cpp
    chattering_test.cpp
    controllers_test.cpp
    desired_path_test.cpp
    integrator_test.cpp
    kinematics_test.cpp
    metrics_test.cpp
    purity_test.cpp
    sensor_test.cpp
    simulator_test.cpp
    trace_test.cpp
    trace_replay_test.cpp
    trajectory_test.cpp
    trig_test.cpp
  LIBS smcsim::core)
target_compile_definitions(smcsim_core_tests PRIVATE
  SMCSIM_CORE_DIR="${PROJECT_SOURCE_DIR}/core")

smcsim_add_suite(smcsim_core_allocation_tests SOURCES allocation_test.cpp LIBS smcsim::core)
# Its replacement operator new and delete are malloc and free: once inlined (-O1 and up), GCC
# pairs a `new` with the `free` inside the replaced delete and warns of a mismatch that is the
# point of the replacement.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(smcsim_core_allocation_tests PRIVATE -Wno-mismatched-new-delete)
endif()
