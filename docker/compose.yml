# docker compose -f docker/compose.yml up --build
# smcsim on http://127.0.0.1:8080 with its SQLite database in the named volume smcsim-data.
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
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - smcsim-data:/data
    stop_grace_period: 15s

volumes:
  smcsim-data:
