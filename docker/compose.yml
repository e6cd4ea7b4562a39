# docker compose -f docker/compose.yml up --build
# smcsim behind Debian's nginx (docker/nginx.conf) on http://127.0.0.1:8080, with its SQLite
# database in the named volume smcsim-data. smcsim itself is not published: only nginx is,
# because nginx bounds header sizes, slow clients and connections that cpp-httplib cannot.
# To listen on every interface, change the nginx port to "8080:8080" (and set SMCSIM_TOKEN).
#
# The cluster profile (README, "Running a cluster"): three smcsim nodes on one PostgreSQL 15
# (Debian's), balanced by the same nginx image on http://127.0.0.1:8081:
#   SMCSIM_DB_PASSWORD=... docker compose -f docker/compose.yml --profile cluster up --build \
#     postgres node1 node2 node3 cluster-nginx
# The nodes carry the network alias "smcsim" on the network "cluster", so nginx.conf's
# `server smcsim:8080` resolves to all three there.
services:
  smcsim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: smcsim:latest
    restart: unless-stopped
    environment:
      SMCSIM_WORKERS: "2"
      # SMCSIM_TOKEN: "change-me"   # require Authorization: Bearer <token> on mutating requests
    expose:
      - "8080"
    volumes:
      - smcsim-data:/data
    stop_grace_period: 15s

  nginx:
    build:
      context: ..
      dockerfile: docker/nginx.Dockerfile
    image: smcsim-nginx:latest
    restart: unless-stopped
    depends_on:
      - smcsim
    ports:
      - "127.0.0.1:8080:8080"

  postgres:
    profiles: ["cluster"]
    build:
      context: ..
      dockerfile: docker/postgres.Dockerfile
    image: smcsim-postgres:latest
    restart: unless-stopped
    environment:
      SMCSIM_DB_PASSWORD: "${SMCSIM_DB_PASSWORD:?set SMCSIM_DB_PASSWORD}"
    volumes:
      - smcsim-pg:/var/lib/postgresql/data
    networks: [cluster]

  node1: &node
    profiles: ["cluster"]
    image: smcsim:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    restart: unless-stopped
    depends_on: [postgres]
    environment:
      # libpq reads the password from PGPASSWORD: it stays out of the URL and the logs.
      SMCSIM_DB: "postgresql://smcsim@postgres:5432/smcsim"
      PGPASSWORD: "${SMCSIM_DB_PASSWORD:?set SMCSIM_DB_PASSWORD}"
      SMCSIM_WORKERS: "2"
      # SMCSIM_TOKEN: "change-me"   # the same on every node
    expose:
      - "8080"
    networks:
      cluster:
        aliases: [smcsim]
    stop_grace_period: 15s
  node2: *node
  node3: *node

  cluster-nginx:
    profiles: ["cluster"]
    build:
      context: ..
      dockerfile: docker/nginx.Dockerfile
    image: smcsim-nginx:latest
    restart: unless-stopped
    depends_on: [node1, node2, node3]
    ports:
      - "127.0.0.1:8081:8080"
    networks: [cluster]

networks:
  cluster:

volumes:
  smcsim-data:
  smcsim-pg:
