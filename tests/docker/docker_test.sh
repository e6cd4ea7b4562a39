#!/usr/bin/env bash
# make docker-test: builds docker/Dockerfile and docker/nginx.Dockerfile with a real Docker
# engine and runs them, on the host network and loopback only.
#
# - Uses the engine at $DOCKER_HOST or /var/run/docker.sock when one answers; otherwise starts
#   its own dockerd (socket, data root and exec root in a mktemp directory, no bridge, no
#   iptables) and stops it at the end.
# - No registry is needed: when the engine has no debian:bookworm-slim, it imports one made by
#   `debootstrap --variant=minbase bookworm` (mirror: the host's apt sources, else debootstrap's
#   default) with the slim image's dpkg and apt settings, kept as a tarball in
#   $SMCSIM_DOCKER_CACHE (default /var/cache/smcsim) for the next run. An image of that name
#   already in the engine (the real one) is used as it is.
# - With 8 GiB of memory available, the work directory (dockerd's data root, the debootstrap
#   root) is a tmpfs: dpkg's fsyncs cost nothing and cleaning up is an unmount
#   (SMCSIM_DOCKER_TMPFS=0 keeps it on disk).
# - Checks: both images build (small build contexts), the container turns healthy through its
#   HEALTHCHECK and runs as the non-root user, the README's walk-through runs against it, a job
#   posted through the nginx image succeeds, `make api-test` passes against both, nginx refuses
#   two of tests/api/nginx_test.cpp's attacks, jobs survive `docker restart` and `docker stop`
#   (volume /data), `docker stop` drains within Docker's 10 s with exit code 0. Reports image
#   sizes and timings.
#
# Needs root (dockerd, debootstrap) and the Debian archive. The last line says
# "docker-test: N passed, M failed"; the exit status is non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.." || exit 1

DOCKER=${DOCKER:-/usr/bin/docker}  # Debian's client (docker.io), not another one earlier in PATH
CACHE_DIR=${SMCSIM_DOCKER_CACHE:-/var/cache/smcsim}
BASE=debian:bookworm-slim
export DOCKER_BUILDKIT=1  # BuildKit reads docker/<name>.Dockerfile.dockerignore

run_id="smcsim-docker-test-$$"
IMAGE="smcsim:docker-test"
NGINX_IMAGE="smcsim-nginx:docker-test"
SERVER="$run_id-server"
NGINX="$run_id-nginx"
VOLUME="$run_id-data"

passed=0
failed=0
own_dockerd_pid=""
tmp=""
start_all=$SECONDS
declare -a timings=()

say() { echo "docker-test: $*"; }
pass() {
  passed=$((passed + 1))
  say "ok    $*"
}
fail() {
  failed=$((failed + 1))
  say "FAIL  $*" >&2
}
# check DESCRIPTION COMMAND...: one counted check.
check() {
  local what=$1
  shift
  if "$@"; then pass "$what"; else fail "$what"; fi
}
timing() { timings+=("$(printf '%-28s %4d s' "$1" "$2")"); }

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  if [ -n "${DOCKER_HOST:-}" ] || [ -S /var/run/docker.sock ]; then
    "$DOCKER" rm -f "$NGINX" "$SERVER" >/dev/null 2>&1
    "$DOCKER" volume rm -f "$VOLUME" >/dev/null 2>&1
  fi
  if [ -n "$own_dockerd_pid" ]; then
    kill -TERM "$own_dockerd_pid" 2>/dev/null
    local deadline=$((SECONDS + 30))
    while kill -0 "$own_dockerd_pid" 2>/dev/null && [ $SECONDS -lt $deadline ]; do sleep 0.2; done
    if kill -0 "$own_dockerd_pid" 2>/dev/null; then
      say "dockerd did not stop in 30 s, killing it" >&2
      kill -KILL "$own_dockerd_pid" 2>/dev/null
      sleep 1
    fi
  fi
  if [ -n "$tmp" ] && [ -d "$tmp" ]; then
    # Whatever dockerd left mounted under its data or exec root, deepest first, then the tmpfs.
    awk -v t="$tmp/" 'index($2, t) == 1 {print $2}' /proc/mounts | sort -r |
      while read -r m; do umount -l "$m" 2>/dev/null; done
    if awk -v t="$tmp" '$2 == t {found = 1} END {exit !found}' /proc/mounts; then
      umount -l "$tmp"
    fi
    rm -rf "$tmp"
  fi
  if [ ${#timings[@]} -gt 0 ]; then
    say "timings:"
    printf '  %s\n' "${timings[@]}"
  fi
  [ $failed -eq 0 ] && [ $rc -ne 0 ] && failed=1  # stopped by a signal or an unexpected error
  say "$passed passed, $failed failed ($((SECONDS - start_all)) s)"
  [ $failed -eq 0 ]
  exit $?
}
trap cleanup EXIT
trap 'say "interrupted" >&2; exit 130' INT TERM

# fatal DESCRIPTION: a failed check that the remaining ones depend on.
fatal() {
  fail "$*"
  exit 1
}

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# wait_until SECONDS COMMAND...: polls COMMAND every 0.2 s until it succeeds or time runs out.
wait_until() {
  local deadline=$((SECONDS + $1))
  shift
  until "$@"; do
    [ $SECONDS -ge $deadline ] && return 1
    sleep 0.2
  done
}

http_status() {  # http_status URL [curl args...]
  local url=$1
  shift
  curl -s -o /dev/null --max-time 10 -w '%{http_code}' "$@" "$url"
}
is_200() { [ "$(http_status "$1")" = 200 ]; }

# The status code nginx answers a raw request with (the attacks are not valid HTTP for curl).
raw_status() {  # raw_status PORT PYTHON-EXPRESSION-FOR-THE-BYTES
  python3 - "$1" "$2" <<'EOF'
import socket, sys
port, payload = int(sys.argv[1]), eval(sys.argv[2])
s = socket.create_connection(("127.0.0.1", port), timeout=20)
try:
    s.sendall(payload)
except OSError:
    pass  # nginx may answer and close before it has read everything
answer = b""
try:
    while b"\r\n" not in answer:
        chunk = s.recv(4096)
        if not chunk:
            break
        answer += chunk
except OSError:
    pass
print(answer[9:12].decode() if answer.startswith(b"HTTP/1.1 ") else "0")
EOF
}

job_field() {  # job_field PORT JOB-PATH FIELD
  curl -s --max-time 10 "http://127.0.0.1:$1$2" |
    python3 -c "import json, sys; print(json.load(sys.stdin).get('$3'))" 2>/dev/null
}
job_status_in() {  # job_status_in PORT JOB-PATH STATUS...
  local status
  status=$(job_field "$1" "$2" status)
  shift 2
  local s
  for s in "$@"; do [ "$status" = "$s" ] && return 0; done
  return 1
}

health() { "$DOCKER" inspect -f '{{if .State.Health}}{{.State.Health.Status}}{{end}}' "$1" 2>/dev/null; }
is_healthy() { [ "$(health "$1")" = healthy ]; }

# The Debian mirror the host's apt uses for bookworm (deb822 or one-line sources), if any.
host_debian_mirror() {
  local f
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    awk 'BEGIN { RS = ""; FS = "\n" }
         { uri = ""; ok = 0
           for (i = 1; i <= NF; i++) {
             if ($i ~ /^URIs:/) { split($i, u, /[ \t]+/); uri = u[2] }
             if ($i ~ /^Suites:/ && ($i " ") ~ /[ \t]bookworm[ \t]/) ok = 1
           }
           if (ok && uri != "") { print uri; exit } }' "$f"
  done
  cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null |
    awk '$1 == "deb" { sub(/\[[^]]*\][ \t]*/, ""); if ($3 == "bookworm") print $2 }'
}

# The registry's slim image is debootstrap's minbase with these settings (debuerreotype): dpkg
# without fsync and without documentation, apt without caches or translations.
make_slim() {  # make_slim ROOT
  local root=$1
  # It deletes under ROOT: never the host's own tree.
  case "$root" in "$tmp"/?*) ;; *) fatal "make_slim: $root is not under $tmp" ;; esac
  [ -d "$root/etc/dpkg" ] || fatal "make_slim: $root is not a debootstrap root"
  echo force-unsafe-io >"$root/etc/dpkg/dpkg.cfg.d/docker-apt-speedup"
  cat >"$root/etc/dpkg/dpkg.cfg.d/docker" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/lintian/overrides/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
path-exclude /usr/share/man/*
EOF
  printf '%s\n' 'Dir::Cache::pkgcache "";' 'Dir::Cache::srcpkgcache "";' \
    >"$root/etc/apt/apt.conf.d/docker-clean"
  echo 'Acquire::GzipIndexes "true";' >"$root/etc/apt/apt.conf.d/docker-gzip-indexes"
  echo 'Acquire::Languages "none";' >"$root/etc/apt/apt.conf.d/docker-no-languages"
  echo 'Apt::AutoRemove::SuggestsImportant "false";' \
    >"$root/etc/apt/apt.conf.d/docker-autoremove-suggests"
  # What those path-excludes would have left out of the packages debootstrap installed.
  find "$root/usr/share/doc" ! -type d ! -name copyright -delete
  find "$root/usr/share/doc" -mindepth 1 -depth -type d -empty -delete
  find "$root/usr/share/locale" -mindepth 1 -maxdepth 1 ! -name locale.alias -exec rm -rf {} +
  rm -rf "$root"/usr/share/{groff,info,linda,man}/* "$root"/usr/share/lintian/overrides/*
  # No package cache or lists; Docker provides resolv.conf and the hostname.
  rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/cache/apt/*.bin "$root"/var/lib/apt/lists/*
  : >"$root/etc/resolv.conf"
  rm -f "$root/etc/hostname"
}

human_size() { python3 -c 'import sys; print(f"{int(sys.argv[1]) / 1e6:.0f} MB")' "$1"; }

# The size BuildKit reports for the build context ("transferring context: 413.45kB"), in bytes.
context_bytes() {
  grep -o 'transferring context: [0-9.]*[kMG]*B' "$1" | tail -n 1 | awk '{print $3}' |
    python3 -c '
import re, sys
m = re.fullmatch(r"([0-9.]+)([kMG]?)B", sys.stdin.read().strip())
print(int(float(m[1]) * {"": 1, "k": 1e3, "M": 1e6, "G": 1e9}[m[2]]) if m else -1)'
}

# --- the engine --------------------------------------------------------------------------------
[ -x "$DOCKER" ] || fatal "no Docker client at $DOCKER (Debian's docker.io; make docker-test installs it)"
tmp=$(mktemp -d /tmp/smcsim-docker-test.XXXXXX) || fatal "mktemp"
chmod 755 "$tmp"
mem_kib=$(awk '/^MemAvailable:/ {print $2}' /proc/meminfo)
if [ "${SMCSIM_DOCKER_TMPFS:-1}" != 0 ] && [ "$(id -u)" = 0 ] &&
  [ "${mem_kib:-0}" -ge $((8 * 1024 * 1024)) ] &&
  mount -t tmpfs -o size=6g,mode=755 smcsim-docker-test "$tmp"; then
  say "work directory $tmp (tmpfs)"
else
  say "work directory $tmp"
fi

if [ -z "${DOCKER_HOST:-}" ] && [ -S /var/run/docker.sock ] && "$DOCKER" version >/dev/null 2>&1; then
  say "using the Docker engine at /var/run/docker.sock"
elif [ -n "${DOCKER_HOST:-}" ]; then
  "$DOCKER" version >/dev/null 2>&1 || fatal "DOCKER_HOST=$DOCKER_HOST does not answer"
  say "using the Docker engine at $DOCKER_HOST"
else
  [ "$(id -u)" = 0 ] || fatal "starting dockerd needs root (or point DOCKER_HOST at a running engine)"
  command -v dockerd >/dev/null || fatal "no dockerd (Debian's docker.io; make docker-test installs it)"
  t=$SECONDS
  dockerd --host "unix://$tmp/docker.sock" --data-root "$tmp/data" --exec-root "$tmp/exec" \
    --pidfile "$tmp/docker.pid" --bridge none --iptables=false --ip-forward=false \
    >"$tmp/dockerd.log" 2>&1 &
  own_dockerd_pid=$!
  export DOCKER_HOST="unix://$tmp/docker.sock"
  engine_up() { kill -0 "$own_dockerd_pid" 2>/dev/null && "$DOCKER" version >/dev/null 2>&1; }
  if ! wait_until 60 engine_up; then
    tail -n 30 "$tmp/dockerd.log" >&2
    fatal "dockerd did not come up within 60 s"
  fi
  say "started dockerd (pid $own_dockerd_pid) on $DOCKER_HOST"
  timing "dockerd start" $((SECONDS - t))
fi
say "engine: $("$DOCKER" version -f 'server {{.Server.Version}}, client {{.Client.Version}}')"

# --- the base image ----------------------------------------------------------------------------
if "$DOCKER" image inspect "$BASE" >/dev/null 2>&1; then
  say "$BASE is already in the engine: using it"
else
  arch=$(dpkg --print-architecture)
  tarball="$CACHE_DIR/debian-bookworm-minbase-slim-$arch.tar"
  if [ -s "$tarball" ]; then
    say "base image from the cached debootstrap $tarball (delete it to make a fresh one)"
  else
    command -v debootstrap >/dev/null || fatal "no debootstrap (make docker-test installs it)"
    mirror=$(host_debian_mirror | head -n 1)
    say "debootstrap --variant=minbase bookworm${mirror:+ from $mirror} (a minute or two, once)"
    t=$SECONDS
    if ! debootstrap --variant=minbase bookworm "$tmp/rootfs" ${mirror:+"$mirror"} \
      >"$tmp/debootstrap.log" 2>&1; then
      tail -n 30 "$tmp/debootstrap.log" >&2
      fatal "debootstrap --variant=minbase bookworm"
    fi
    make_slim "$tmp/rootfs"
    mkdir -p "$CACHE_DIR" || fatal "mkdir $CACHE_DIR"
    tar --numeric-owner -C "$tmp/rootfs" -cf "$tarball.$$" . && mv "$tarball.$$" "$tarball" ||
      fatal "writing $tarball"
    rm -rf "$tmp/rootfs"
    timing "debootstrap" $((SECONDS - t))
  fi
  t=$SECONDS
  "$DOCKER" import --change 'CMD ["bash"]' "$tarball" "$BASE" >/dev/null ||
    fatal "docker import $tarball as $BASE"
  say "imported $tarball as $BASE ($(human_size "$("$DOCKER" image inspect -f '{{.Size}}' "$BASE")"))"
  timing "docker import" $((SECONDS - t))
fi

# --- the images --------------------------------------------------------------------------------
# Both at once: the server's compile takes the CPUs, nginx's apt-get mostly the network.
say "building $IMAGE (compiles the server: several minutes) and $NGINX_IMAGE"
# The whole output goes to LOG; the steps and the compiler's progress also to the terminal.
# The context has no .git: the commit GET /v1/version reports is passed in.
COMMIT=$(git rev-parse --verify HEAD 2>/dev/null || echo unknown)
build() {  # build NAME DOCKERFILE TAG LOG
  local t0=$SECONDS args=()
  [ "$1" = server ] && args=(--build-arg SMCSIM_GIT_COMMIT="$COMMIT")
  "$DOCKER" build --network host --progress plain "${args[@]}" -f "$2" -t "$3" . 2>&1 | tee "$4" |
    grep --line-buffered -E '^#[0-9]+ (\[[a-z0-9 /]+\] |[0-9.]+ \[[0-9]+/[0-9]+\] |DONE [1-9])|ERROR' |
    awk -v name="$1" '!seen[$0]++ { print "  [" name "] " substr($0, 1, 110); fflush() }'
  local rc=${PIPESTATUS[0]}
  echo $((SECONDS - t0)) >"$4.seconds"
  return "$rc"
}
build server docker/Dockerfile "$IMAGE" "$tmp/build-server.log" &
server_build=$!
build nginx docker/nginx.Dockerfile "$NGINX_IMAGE" "$tmp/build-nginx.log" &
nginx_build=$!
wait $server_build
server_rc=$?
wait $nginx_build
nginx_rc=$?
timing "server image build" "$(cat "$tmp/build-server.log.seconds")"
timing "nginx image build" "$(cat "$tmp/build-nginx.log.seconds")"
for pair in "server:$server_rc" "nginx:$nginx_rc"; do
  name=${pair%%:*} rc=${pair#*:}
  if [ "$rc" -ne 0 ]; then
    tail -n 40 "$tmp/build-$name.log" >&2
    fail "docker build of the $name image (exit $rc)"
  else
    pass "docker build of the $name image"
  fi
done
[ "$server_rc" -eq 0 ] && [ "$nginx_rc" -eq 0 ] || exit 1

# The contexts hold what the Dockerfiles copy, not build/ or data/ (docker/*.dockerignore).
for name in server nginx; do
  bytes=$(context_bytes "$tmp/build-$name.log")
  check "$name build context is small: $bytes bytes (under 5 MB)" \
    test "$bytes" -ge 0 -a "$bytes" -lt 5000000
done

for image in "$IMAGE" "$NGINX_IMAGE" "$BASE"; do
  say "image size: $image $(human_size "$("$DOCKER" image inspect -f '{{.Size}}' "$image")")"
done
if [ -n "${tarball:-}" ]; then
  say "(the base here is debootstrap's minbase made slim, not the registry's image)"
fi

# --- the server container ----------------------------------------------------------------------
t_checks=$SECONDS
port=$(free_port)
base="http://127.0.0.1:$port"
"$DOCKER" volume create "$VOLUME" >/dev/null || fatal "docker volume create"
"$DOCKER" run -d --name "$SERVER" --network host -e SMCSIM_HOST=127.0.0.1 -e SMCSIM_PORT="$port" \
  -v "$VOLUME:/data" "$IMAGE" >/dev/null || fatal "docker run $IMAGE"
say "server container on $base"

t=$SECONDS
if wait_until 90 is_healthy "$SERVER"; then
  pass "container turns healthy through its HEALTHCHECK ($((SECONDS - t)) s)"
else
  "$DOCKER" logs --tail 30 "$SERVER" >&2
  fatal "container turns healthy (health: $(health "$SERVER"))"
fi

pid=$("$DOCKER" inspect -f '{{.State.Pid}}' "$SERVER")
uids=$(awk '/^Uid:/ {print $2, $3, $4, $5}' "/proc/$pid/status" 2>/dev/null)
check "the server process runs as the non-root user smcsim (uid 10001; /proc: $uids)" \
  test "$uids" = "10001 10001 10001 10001" -a "$("$DOCKER" exec "$SERVER" id -un)" = smcsim

# The README's walk-through, as Readme.WalkthroughRuns runs it, against the container.
mkdir -p "$tmp/walkthrough"
{
  echo "set -euo pipefail"
  sed -n '/<!-- walkthrough:begin -->/,/<!-- walkthrough:end -->/p' README.md |
    sed '1,/^```sh$/d; /^```$/,$d' | sed "s#http://127.0.0.1:8080#$base#g"
} >"$tmp/walkthrough/walkthrough.sh"
walkthrough_ok() {
  local out="$tmp/walkthrough/out.txt"
  grep -q curl "$tmp/walkthrough/walkthrough.sh" || { say "no walk-through in README.md" >&2; return 1; }
  (cd "$tmp/walkthrough" && timeout 120 bash walkthrough.sh) >"$out" 2>&1 ||
    { cat "$out" >&2; return 1; }
  grep -q '"status":"succeeded"' "$out" && grep -q tau0_min "$out" &&
    [ "$(head -n 1 "$tmp/walkthrough/trace.csv")" = "t_s,q1_rad,q2_rad,tau1_N_m,tau2_N_m" ] &&
    [ "$(($(wc -l <"$tmp/walkthrough/trace.csv") - 1))" = 5001 ] &&
    [ "$(head -n 1 "$tmp/walkthrough/dashboard.svg")" = '<?xml version="1.0" encoding="UTF-8"?>' ] ||
    { cat "$out" >&2; return 1; }
}
check "the README's walk-through runs against the container (trace.csv 5001 rows, dashboard.svg)" \
  walkthrough_ok
job=$(sed -n 's/^job: //p' "$tmp/walkthrough/out.txt" 2>/dev/null | head -n 1)

# --- nginx in front ----------------------------------------------------------------------------
nport=$(free_port)
while [ "$nport" = "$port" ]; do nport=$(free_port); done
nbase="http://127.0.0.1:$nport"
# docker/nginx.conf with its listen and upstream moved to loopback, as tests/api/nginx_test.cpp
# does; each must occur exactly once, so a drift of the file fails here.
python3 - docker/nginx.conf "$tmp/nginx.conf" "$nport" "$port" <<'EOF' || fatal "rewrite docker/nginx.conf"
import sys
src, dst, nport, port = sys.argv[1:]
text = open(src).read()
for old, new in (("listen 8080;", f"listen 127.0.0.1:{nport};"),
                 ("server smcsim:8080;", f"server 127.0.0.1:{port};")):
    if text.count(old) != 1:
        sys.exit(f"docker/nginx.conf: expected exactly one {old!r}")
    text = text.replace(old, new)
open(dst, "w").write(text)
EOF
chmod 644 "$tmp/nginx.conf"
"$DOCKER" run -d --name "$NGINX" --network host -v "$tmp/nginx.conf:/etc/nginx/nginx.conf:ro" \
  "$NGINX_IMAGE" >/dev/null || fatal "docker run $NGINX_IMAGE"
if wait_until 30 is_200 "$nbase/healthz"; then
  pass "nginx container proxies /healthz to the server ($nbase -> $base)"
else
  "$DOCKER" logs --tail 30 "$NGINX" >&2
  fatal "nginx container answers /healthz on $nbase"
fi

posted=$(curl -s -o /dev/null --max-time 10 -w '%{http_code} %header{location}' -X POST \
  "$nbase/v1/jobs" -H 'Content-Type: application/json' -d '{"name": "through nginx"}')
njob=${posted#* }
if [ "${posted%% *}" = 202 ] && [ -n "$njob" ] &&
  wait_until 60 job_status_in "$nport" "$njob" succeeded failed canceled &&
  job_status_in "$nport" "$njob" succeeded; then
  pass "a job posted through nginx succeeds ($njob)"
else
  fail "a job posted through nginx succeeds (POST: $posted, status: $(job_field "$nport" "$njob" status))"
fi

# Two of the attacks tests/api/nginx_test.cpp replays: a 20 kB request line (CVE-2025-53628)
# and a chunked body over 1 MiB (CVE-2025-46728), both ended by nginx.
code=$(raw_status "$nport" "b'GET /' + b'a' * 20000 + b' HTTP/1.1\r\nHost: x\r\n\r\n'")
check "nginx refuses a 20 kB request line: $code (want 414)" test "$code" = 414
code=$(raw_status "$nport" "b'POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n' + (b'10000\r\n' + b' ' * 65536 + b'\r\n') * 24 + b'0\r\n\r\n'")
check "nginx refuses a 1.5 MiB chunked body: $code (want 413)" test "$code" = 413
check "the server is still ready after the attacks" is_200 "$base/readyz"
# The black-box contract test, as the README tells a user to run it: against the container
# directly and through the nginx container (issue 14's "make api-test URL=...").
api_test() {
  local out=$tmp/api-test-$1.txt
  shift
  make --no-print-directory api-test "$@" >"$out" 2>&1 || { tail -n 30 "$out" >&2; return 1; }
  grep -q ', 0 failures' "$out"
}
check "make api-test URL=$base passes against the container" api_test direct URL="$base"
check "make api-test URL=$nbase PROXY=1 passes through nginx" api_test nginx URL="$nbase" PROXY=1
version=$(curl -s --max-time 10 "$base/v1/version")
check "GET /v1/version names the commit the image was built from ($COMMIT): $version" \
  grep -qF "\"commit\":\"$COMMIT\"" <<<"$version"

# --- the volume across restarts and a draining stop --------------------------------------------
if [ -n "$job" ]; then
  t=$SECONDS
  "$DOCKER" restart "$SERVER" >/dev/null || fail "docker restart"
  say "docker restart took $((SECONDS - t)) s"
  rows=0
  if wait_until 60 is_200 "$base/readyz"; then
    rows=$(curl -s --max-time 30 "$base$job/trace?format=csv&channels=t" | wc -l)
  fi
  check "the walk-through's job survives docker restart (succeeded, trace of $((rows - 1)) rows)" \
    test "$(job_field "$port" "$job" status)" = succeeded -a "$rows" = 5002
else
  fail "the walk-through's job survives docker restart (no job id in the walk-through's output)"
fi

# A job that runs for minutes (2e6 periods of 1000 RK4 substeps) is running when the stop comes:
# it gets its grace period, goes back to the queue, and the process exits 0 before Docker's
# 10 s SIGKILL.
long=$(curl -s -o /dev/null --max-time 10 -w '%header{location}' -X POST "$base/v1/jobs" \
  -H 'Content-Type: application/json' \
  -d '{"name": "long", "simulation": {"duration": 2000, "substeps": 1000, "record_every": 1000}}')
if [ -n "$long" ] && wait_until 30 job_status_in "$port" "$long" running; then
  t0=$(date +%s.%N)
  "$DOCKER" stop "$SERVER" >/dev/null
  t1=$(date +%s.%N)
  stop_s=$(python3 -c "print(f'{$t1 - $t0:.1f}')")
  state=$("$DOCKER" inspect -f '{{.State.ExitCode}} {{.State.OOMKilled}}' "$SERVER")
  check "docker stop with a job running drains in $stop_s s (< 10) and exits 0 (exit, OOM: $state)" \
    python3 -c "import sys; sys.exit(not ($stop_s < 10 and '$state' == '0 false'))"
  "$DOCKER" logs --tail 4 "$SERVER" 2>&1 | sed 's/^/  server log: /'
  "$DOCKER" start "$SERVER" >/dev/null || fail "docker start"
  if wait_until 60 is_200 "$base/readyz"; then
    status=$(job_field "$port" "$long" status)
    check "the running job is back after docker stop and start (status $status)" \
      job_status_in "$port" "$long" queued running
    curl -s -o /dev/null --max-time 10 -X DELETE "$base$long"
  else
    fail "the server is ready again after docker start"
  fi
else
  fail "a long job is running before docker stop (posted: '$long')"
fi
timing "container checks" $((SECONDS - t_checks))
