# Debian 12's PostgreSQL 15 for the cluster profile of docker/compose.yml: the database every
# smcsim node shares (store and queue). The data is in the volume at /var/lib/postgresql/data;
# the first start creates the cluster, the role `smcsim` with the password in
# $SMCSIM_DB_PASSWORD, and the database `smcsim` it owns.
FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends postgresql-15 \
 && rm -rf /var/lib/apt/lists/*
COPY docker/postgres-entrypoint.sh /usr/local/bin/postgres-entrypoint.sh
ENV PGDATA=/var/lib/postgresql/data
USER postgres
EXPOSE 5432
STOPSIGNAL SIGINT
HEALTHCHECK --interval=5s --timeout=3s --start-period=30s --retries=5 \
  CMD ["/usr/lib/postgresql/15/bin/pg_isready", "-h", "127.0.0.1", "-U", "smcsim", "-d", "smcsim"]
ENTRYPOINT ["/bin/sh", "/usr/local/bin/postgres-entrypoint.sh"]
