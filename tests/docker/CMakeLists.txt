# Keeps docker/Dockerfile honest without a Docker engine: its packages exist in Debian 12, its
# runtime stage provides every shared library of the smcsim binary built here, its build stage
# copies every folder CMake reads, and the .dockerignore files let in exactly what is copied.
# `make docker-test` (docker_test.sh, not part of ctest) builds and runs the images for real.
smcsim_add_suite(smcsim_docker_tests SOURCES dockerfile_test.cpp)
target_compile_definitions(smcsim_docker_tests PRIVATE
  SMCSIM_DOCKERFILE="${PROJECT_SOURCE_DIR}/docker/Dockerfile"
  SMCSIM_BINARY="$<TARGET_FILE:smcsim>")
add_dependencies(smcsim_docker_tests smcsim)
