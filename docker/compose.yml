# docker compose -f docker/compose.yml up --build
# smcsim behind Debian's nginx (docker/nginx.conf) on http://127.0.0.1:8080, with its SQLite
# database in the named volume smcsim-data. smcsim itself is not published: only nginx is,
# because nginx bounds header sizes, slow clients and connections that cpp-httplib cannot.
# To listen on every interface, change the nginx port to "8080:8080" (and set SMCSIM_TOKEN).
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

volumes:
  smcsim-data:
