# smcsim server image. Build from the repository root:
#   docker build -f docker/Dockerfile -t smcsim .
#   docker run --rm -p 8080:8080 -v smcsim-data:/data smcsim
# Every package below must exist in Debian 12 and the runtime stage must provide every shared
# library of the binary: tests/docker checks both without a Docker engine.

# ---- build stage: compilers and -dev packages ----------------------------------------------------
FROM debian:bookworm-slim AS build
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      cmake g++ make ninja-build pkg-config \
      libcpp-httplib-dev nlohmann-json3-dev libeigen3-dev libsqlite3-dev libpagmo-dev libzstd-dev zlib1g-dev \
      libpq-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY CMakeLists.txt ./
COPY core core
COPY server server
# The server compiles the JSON Schemas in (server/CMakeLists.txt reads them at configure time).
COPY schemas schemas
# No .git in the build context: the commit GET /v1/version reports is given, e.g.
#   docker build --build-arg SMCSIM_GIT_COMMIT=$(git rev-parse HEAD) -f docker/Dockerfile .
ARG SMCSIM_GIT_COMMIT=unknown
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSMCSIM_BUILD_TESTS=OFF \
      -DSMCSIM_GIT_COMMIT=${SMCSIM_GIT_COMMIT} \
 && cmake --build /build --target smcsim \
 && strip /build/server/smcsim

# ---- runtime stage: only the shared libraries the binary links ----------------------------------
FROM debian:bookworm-slim AS runtime
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      libstdc++6 libgcc-s1 libc6 libsqlite3-0 libcpp-httplib0.11 libssl3 zlib1g libbrotli1 \
      libpagmo8 libboost-serialization1.74.0 libtbb12 libzstd1 libpq5 \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin smcsim \
 && mkdir -p /data && chown smcsim:smcsim /data
COPY --from=build /build/server/smcsim /usr/local/bin/smcsim
USER smcsim
ENV SMCSIM_HOST=0.0.0.0 \
    SMCSIM_PORT=8080 \
    SMCSIM_DB=/data/smcsim.db \
    SMCSIM_WORKERS=2
VOLUME /data
EXPOSE 8080
# SIGTERM drains: running jobs get a grace period, queued ones stay queued in the DB.
STOPSIGNAL SIGTERM
# The binary's own client: no curl or wget in the image.
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD ["/bin/sh", "-c", "exec smcsim --healthcheck http://127.0.0.1:${SMCSIM_PORT}/healthz"]
ENTRYPOINT ["smcsim"]
