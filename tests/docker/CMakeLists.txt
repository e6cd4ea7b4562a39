# Keeps docker/Dockerfile honest without a Docker engine: its packages exist in Debian 12 and its
# runtime stage provides every shared library of the smcsim binary built here.
smcsim_add_suite(smcsim_docker_tests SOURCES dockerfile_test.cpp)
target_compile_definitions(smcsim_docker_tests PRIVATE
  SMCSIM_DOCKERFILE="${PROJECT_SOURCE_DIR}/docker/Dockerfile"
  SMCSIM_BINARY="$<TARGET_FILE:smcsim>")
add_dependencies(smcsim_docker_tests smcsim)
