# smcsim: a thin wrapper over cmake/ctest. The README's two commands are `make run` and `make test`.
#
#   make run     install missing Debian packages, Release build, start the server
#   make test    install missing Debian packages, Debug build with ASan+UBSan, run every suite
#   make test-tsan  the server and API suites under ThreadSanitizer
#   make build-release  the Release server of `make run`, without starting it
#   make bench   Release build with Google Benchmark, run smcsim_bench
#   make docs-images  regenerate docs/*.svg (the README's pictures: jobs, sweeps, the study) with the server
#   make fuzz    libFuzzer targets (clang, ASan+UBSan), each for FUZZ_SECONDS from tests/fuzz/corpus
#   make docker-test  build both Docker images with a real engine and run them (root; 10-15 min)
#   make api-lint  schemas/openapi.json under two independent validators (npm, pinned versions)
#   make api-test URL=http://host:port [TOKEN=...] [PROXY=1]  the black-box contract test against a
#                running server, PROXY=1 behind nginx (tests/contract/contract_test.py; `make test`
#                runs it on its own server and through docker/nginx.conf)
# Overrides: HOST, PORT, DB, WORKERS (make run); JOBS (parallel build jobs); BENCH_ARGS;
# FUZZ_SECONDS (default 60).

HOST    ?= 127.0.0.1
PORT    ?= 8080
DB      ?= ./data/smcsim.db
WORKERS ?= 2
JOBS    ?= $(shell nproc 2>/dev/null || echo 2)
BENCH_ARGS ?=
FUZZ_SECONDS ?= 60
FUZZ_TARGETS := job_spec sweep_spec query trace_decode

BUILD_PACKAGES := cmake g++ make ninja-build pkg-config \
                  libcpp-httplib-dev nlohmann-json3-dev libeigen3-dev libsqlite3-dev libpagmo-dev \
                  libzstd-dev zlib1g-dev libpq-dev
TEST_PACKAGES  := libgtest-dev libgmock-dev python3 python3-jsonschema curl libxml2-utils librsvg2-bin \
                  chromium poppler-utils nginx-light postgresql-15
BENCH_PACKAGES := libbenchmark-dev
FUZZ_PACKAGES  := clang libclang-rt-14-dev
DOCKER_PACKAGES := docker.io debootstrap debian-archive-keyring gpgv python3 curl

CMAKE_GENERATOR := $(shell command -v ninja >/dev/null 2>&1 && echo Ninja || echo "Unix Makefiles")

.PHONY: run test test-tsan bench fuzz docs-images build-release build-debug deps deps-test deps-bench deps-fuzz deps-node deps-node-debian api-lint api-test format clean help

help:
	@awk '!/^#/ {exit} {print}' Makefile | sed 's/^# \{0,1\}//'

# --- dependencies ------------------------------------------------------------------------------
# Installs only what is missing, says what it installs, and stops with a clear message when it
# cannot (not root and no sudo).
define install_missing
	@missing=""; \
	for p in $(1); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -z "$$missing" ]; then echo "deps: all required Debian packages are installed"; exit 0; fi; \
	echo "deps: installing missing Debian packages:$$missing"; \
	if [ "$$(id -u)" = 0 ]; then SUDO=""; \
	elif command -v sudo >/dev/null 2>&1; then SUDO="sudo"; \
	else echo "deps: error: need root or sudo to run apt-get install$$missing" >&2; exit 1; fi; \
	$$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq || { echo "deps: error: apt-get update failed" >&2; exit 1; }; \
	$$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing \
	  || { echo "deps: error: apt-get install$$missing failed" >&2; exit 1; }
endef

deps:
	$(call install_missing,$(BUILD_PACKAGES))

# The Dockerfile test asks apt-cache about Debian's packages: it needs the package lists.
deps-test:
	$(call install_missing,$(BUILD_PACKAGES) $(TEST_PACKAGES))
	@if ! ls /var/lib/apt/lists/*_Packages* >/dev/null 2>&1; then \
	  echo "deps: fetching the Debian package lists (apt-get update) for the Dockerfile test"; \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq; else sudo apt-get update -qq; fi \
	    || { echo "deps: error: apt-get update failed" >&2; exit 1; }; \
	fi

deps-bench:
	$(call install_missing,$(BUILD_PACKAGES) $(BENCH_PACKAGES))

deps-fuzz:
	$(call install_missing,$(BUILD_PACKAGES) $(FUZZ_PACKAGES))

# Node.js and npm: any that is on the PATH (this machine's may come from NodeSource), else
# Debian's (Node 18, enough for the pinned validators).
deps-node:
	@if command -v npm >/dev/null 2>&1; then echo "deps: npm $$(npm --version) with node $$(node --version)"; \
	else $(MAKE) --no-print-directory deps-node-debian; fi

deps-node-debian:
	$(call install_missing,nodejs npm)

# --- builds ------------------------------------------------------------------------------------
build-release: deps
	cmake -S . -B build/release -G "$(CMAKE_GENERATOR)" -DCMAKE_BUILD_TYPE=Release \
	  -DSMCSIM_BUILD_TESTS=OFF
	cmake --build build/release --target smcsim -j $(JOBS)

build-debug: deps-test
	cmake -S . -B build/debug -G "$(CMAKE_GENERATOR)" -DCMAKE_BUILD_TYPE=Debug \
	  -DSMCSIM_BUILD_TESTS=ON -DSMCSIM_SANITIZE=address,undefined
	cmake --build build/debug -j $(JOBS)

# --- the commands ------------------------------------------------------------------------------
run: build-release
	@mkdir -p "$(dir $(DB))"
	exec build/release/server/smcsim --host "$(HOST)" --port "$(PORT)" --db "$(DB)" --workers "$(WORKERS)"

test: build-debug
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir build/debug --output-on-failure -j $(JOBS)

# The server, worker pool and API suites under ThreadSanitizer (tests/tsan.supp: httplib's
# uninstrumented library only). Only their executables are built: the core's suites do not run
# under TSan.
test-tsan: deps-test
	cmake -S . -B build/tsan -G "$(CMAKE_GENERATOR)" -DCMAKE_BUILD_TYPE=Debug \
	  -DSMCSIM_BUILD_TESTS=ON -DSMCSIM_SANITIZE=thread
	cmake --build build/tsan -j $(JOBS) --target smcsim smcsim_server_tests smcsim_api_tests
	TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$(CURDIR)/tests/tsan.supp" \
	  ctest --test-dir build/tsan --output-on-failure -j $(JOBS) \
	  -R '^(AppTest|ChangeFeed|Slots|LifoPool|LiveApi|DesiredCacheTest|JobStoreTest|StoreContract|WalCheckpointerTest|Health|JobsApi|JobsApiOneWorker|JobsApiWithToken|Lifecycle|PlotsApi|Report|SchemaCorpus|Readme|SweepsApi|SweepsApiRestart|SweepsApiWithToken|StudiesApi|StudiesAdmission|DiskFull|TraceRetention|MeasuredLoop|MeasuredLoopRetention|MeasuredLoopRestart|StrictInput|StrictJson|ResimulationCache)\.'

bench: deps-bench
	cmake -S . -B build/bench -G "$(CMAKE_GENERATOR)" -DCMAKE_BUILD_TYPE=Release \
	  -DSMCSIM_BUILD_TESTS=OFF -DSMCSIM_BUILD_BENCHMARKS=ON
	cmake --build build/bench --target smcsim_bench -j $(JOBS)
	build/bench/tests/bench/smcsim_bench $(BENCH_ARGS)

# The README's pictures, drawn by the server itself.
docs-images: build-release
	docs/make_images.sh build/release/server/smcsim

# New inputs go to build/fuzz/corpus/<target>; the committed seeds are read, not written. A crash
# leaves its input as build/fuzz/crash-* and fails the target.
fuzz: deps-fuzz
	cmake -S . -B build/fuzz -G "$(CMAKE_GENERATOR)" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_COMPILER=clang++ -DSMCSIM_BUILD_TESTS=OFF -DSMCSIM_BUILD_FUZZERS=ON \
	  -DSMCSIM_SANITIZE=address,undefined
	cmake --build build/fuzz -j $(JOBS)
	@for t in $(FUZZ_TARGETS); do \
	  mkdir -p build/fuzz/corpus/$$t; \
	  echo "fuzz: $$t for $(FUZZ_SECONDS) s"; \
	  ( cd build/fuzz && tests/fuzz/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=60 \
	      -rss_limit_mb=4096 -print_final_stats=1 corpus/$$t $(CURDIR)/tests/fuzz/corpus/$$t \
	      > fuzz_$$t.log 2>&1 ); rc=$$?; \
	  tail -n 12 build/fuzz/fuzz_$$t.log; \
	  if [ $$rc -ne 0 ]; then \
	    echo "fuzz: $$t failed (exit $$rc); log build/fuzz/fuzz_$$t.log, input build/fuzz/crash-*" >&2; \
	    exit 1; \
	  fi; \
	done

# Builds docker/Dockerfile and docker/nginx.Dockerfile with Debian's Docker engine and runs them
# on loopback (tests/docker/docker_test.sh). Needs root: it starts its own dockerd when none
# runs, and makes the base image with debootstrap (cached in /var/cache/smcsim).
.PHONY: docker-test
# Two OpenAPI validators nobody here wrote, at the versions tests/contract/package-lock.json pins.
api-lint: deps-node
	cd tests/contract && npm ci --no-audit --no-fund --loglevel=error
	tests/contract/node_modules/.bin/redocly lint --format=stylish schemas/openapi.json
	tests/contract/node_modules/.bin/swagger-cli validate schemas/openapi.json

# Every operation of schemas/openapi.json against a running smcsim (the Docker image, one behind
# nginx, ...); it deletes what it creates. TOKEN: the server's --token (default $SMCSIM_TOKEN),
# handed over in the environment, never echoed. PROXY=1: a reverse proxy answers chunked and
# oversized bodies itself (docker/nginx.conf), so only their status class is checked.
api-test:
	@if [ -z "$(URL)" ]; then echo "usage: make api-test URL=http://host:port [TOKEN=...] [PROXY=1]" >&2; exit 2; fi
	$(call install_missing,python3 python3-jsonschema)
	@echo "tests/contract/contract_test.py --url $(URL)$(if $(PROXY), --proxy)$(if $(TOKEN), (TOKEN from the command line))"
	@$(if $(TOKEN),SMCSIM_TOKEN='$(TOKEN)') /usr/bin/python3 tests/contract/contract_test.py --url '$(URL)'$(if $(PROXY), --proxy)

docker-test:
	$(call install_missing,$(DOCKER_PACKAGES))
	tests/docker/docker_test.sh

format:
	find core server tests -name '*.cpp' -o -name '*.hpp' | xargs clang-format -i

clean:
	rm -rf build
