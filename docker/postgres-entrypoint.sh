#!/bin/sh
# The cluster profile's database (docker/postgres.Dockerfile): on the first start, initdb, the
# role smcsim (password $SMCSIM_DB_PASSWORD, required) and its database smcsim; then the server
# in the foreground, listening on every interface of the container's network with password
# (scram-sha-256) authentication.
set -eu
bin=/usr/lib/postgresql/15/bin
if [ ! -s "$PGDATA/PG_VERSION" ]; then
  : "${SMCSIM_DB_PASSWORD:?set SMCSIM_DB_PASSWORD for the role smcsim}"
  "$bin/initdb" -D "$PGDATA" -U postgres -E UTF8 --auth-local=peer --auth-host=scram-sha-256
  echo "host all all all scram-sha-256" >> "$PGDATA/pg_hba.conf"
  # Single-user mode: no server listens before the role has its password.
  printf "CREATE ROLE smcsim LOGIN PASSWORD '%s';\n" "$SMCSIM_DB_PASSWORD" |
    "$bin/postgres" --single -D "$PGDATA" -j postgres >/dev/null
  echo "CREATE DATABASE smcsim OWNER smcsim;" |
    "$bin/postgres" --single -D "$PGDATA" -j postgres >/dev/null
fi
# Three nodes, each a pool of at most 12 connections (PgStore::kMaxConnections) and a listener.
exec "$bin/postgres" -D "$PGDATA" -c listen_addresses='*' -c max_connections=100
