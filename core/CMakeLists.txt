add_library(smcsim_core
  src/actuator.cpp
  src/arm.cpp
  src/bounds.cpp
  src/chattering.cpp
  src/controllers.cpp
  src/desired_path.cpp
  src/errors.cpp
  src/kinematics.cpp
  src/metrics.cpp
  src/sensor.cpp
  src/simulator.cpp
  src/trace.cpp
  src/trace_replay.cpp
  src/trajectory.cpp
)
add_library(smcsim::core ALIAS smcsim_core)
target_include_directories(smcsim_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_features(smcsim_core PUBLIC cxx_std_20)
# The core is pure numerics: Eigen and the C++ standard library, nothing else.
target_link_libraries(smcsim_core PUBLIC Eigen3::Eigen)
smcsim_target_warnings(smcsim_core)
# No fused multiply-add contraction: a run is the same IEEE operations in whatever code
# evaluates it (a lane of simulate_pair(), the scalar loop, a header inlined elsewhere), so a
# sweep point re-simulated alone matches what it stored, on targets with FMA too (arm64).
# PUBLIC because the dynamics are inline in the headers.
target_compile_options(smcsim_core PUBLIC $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)

# Enforce the purity rule at configure time: anything else linked to the core is an error.
get_target_property(smcsim_core_links smcsim_core LINK_LIBRARIES)
foreach(lib IN LISTS smcsim_core_links)
  if(NOT lib STREQUAL "Eigen3::Eigen")
    message(FATAL_ERROR "smcsim::core must link Eigen only, found '${lib}'")
  endif()
endforeach()

# The spectrum's FFT multiplies std::complex numbers: without this GCC checks every product for
# NaN and calls __muldc3 (C99 Annex G), 20 % of the transform. The results are the same for
# finite values, and torques are finite.
set_source_files_properties(src/metrics.cpp PROPERTIES
  COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU>:-fcx-limited-range>")
