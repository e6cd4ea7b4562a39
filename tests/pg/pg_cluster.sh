#!/bin/sh
# A throw-away PostgreSQL cluster for the Pg.* test runs (the ctest fixture smcsim_pg).
#
#   pg_cluster.sh start DIR PORT   a fresh cluster in DIR, listening on DIR/.s.PGSQL.PORT only
#   pg_cluster.sh restart DIR      pg_ctl restart with the options start used (fault tests)
#   pg_cluster.sh pause DIR        stop the server, keeping the data (fault tests)
#   pg_cluster.sh resume DIR       start it again after a pause
#   pg_cluster.sh stop DIR         stop it and remove DIR; succeeds when DIR is absent
#
# Trust authentication, superuser "postgres". fsync and full-page writes are off: the data is
# discarded after the run, so durability would only cost time.
set -eu

bin=/usr/lib/postgresql/15/bin
usage() { echo "usage: $0 start DIR PORT | restart DIR | pause DIR | resume DIR | stop DIR" >&2; exit 2; }
fail() {
  echo "pg_cluster.sh: error: $*" >&2
  [ -f "$dir/log" ] && { echo "--- last lines of $dir/log:" >&2; tail -n 30 "$dir/log" >&2; }
  exit 1
}
# The server refuses to run as root, so as root the cluster belongs to the postgres user.
as_owner() {
  if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

[ $# -ge 2 ] || usage
cmd=$1 dir=$2
case $cmd in
  start)
    [ $# = 3 ] || usage
    port=$3
    [ -x "$bin/initdb" ] || fail "$bin/initdb not found (install postgresql-15)"
    case $dir in /*) ;; *) fail "DIR must be absolute: $dir" ;; esac
    # A cluster left over from an interrupted run would still hold the socket.
    if [ -f "$dir/data/postmaster.pid" ]; then
      as_owner "$bin/pg_ctl" -D "$dir/data" -m immediate stop >/dev/null 2>&1 || true
    fi
    rm -rf "$dir"
    mkdir -p "$dir" && chmod 0755 "$dir"
    [ "$(id -u)" = 0 ] && chown postgres:postgres "$dir"
    cd "$dir"  # postgres may not be able to read the caller's working directory
    as_owner "$bin/initdb" -D "$dir/data" -A trust -U postgres -E UTF8 --no-sync \
      >"$dir/initdb.log" 2>&1 || { cat "$dir/initdb.log" >&2; fail "initdb -D $dir/data failed"; }
    # Unix socket only (listen_addresses=''): the port just names the socket file, so it cannot
    # collide with another server. max_connections: every server of a parallel ctest run
    # holds a pool.
    echo "-p $port -k $dir -c listen_addresses='' -c fsync=off -c full_page_writes=off" \
      "-c max_connections=300" >"$dir/options"
    as_owner "$bin/pg_ctl" -D "$dir/data" -w -l "$dir/log" -o "$(cat "$dir/options")" start \
      >/dev/null || fail "pg_ctl start failed (DIR $dir, port $port)"
    echo "pg_cluster.sh: PostgreSQL running, socket $dir/.s.PGSQL.$port"
    ;;
  restart)
    [ -f "$dir/options" ] || fail "no cluster in $dir (run start first)"
    cd "$dir"
    as_owner "$bin/pg_ctl" -D "$dir/data" -w -m fast -l "$dir/log" -o "$(cat "$dir/options")" \
      restart >/dev/null || fail "pg_ctl restart failed (DIR $dir)"
    ;;
  pause)
    [ -f "$dir/options" ] || fail "no cluster in $dir (run start first)"
    cd "$dir"
    as_owner "$bin/pg_ctl" -D "$dir/data" -w -m fast stop >/dev/null \
      || fail "pg_ctl stop failed (DIR $dir)"
    ;;
  resume)
    [ -f "$dir/options" ] || fail "no cluster in $dir (run start first)"
    cd "$dir"
    as_owner "$bin/pg_ctl" -D "$dir/data" -w -l "$dir/log" -o "$(cat "$dir/options")" start \
      >/dev/null || fail "pg_ctl start failed (DIR $dir)"
    ;;
  stop)
    [ -d "$dir" ] || exit 0
    cd /
    if [ -f "$dir/data/postmaster.pid" ]; then
      as_owner "$bin/pg_ctl" -D "$dir/data" -w -m fast stop >/dev/null \
        || fail "pg_ctl stop failed (DIR $dir)"
    fi
    rm -rf "$dir"
    ;;
  *) usage ;;
esac
