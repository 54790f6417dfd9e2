# Attune for a clinic: the server and PostgreSQL, and (profile "tls") Caddy in front for HTTPS.
#   cp .env.example .env        # then edit: ATTUNE_PUBLIC_URL, ATTUNE_ADMIN_USERNAME, ...
#   deploy/make-secrets          # random passwords in ./secrets (never in .env)
#   docker compose --profile tls up -d
# docs/deploy.md says how to start, upgrade, back up, restore and rotate the secrets.

services:
  db:
    image: postgres:16
    environment:
      POSTGRES_DB: attune
      POSTGRES_USER: attune
      POSTGRES_PASSWORD_FILE: /run/secrets/postgres_password
    secrets:
      - postgres_password
    volumes:
      - db-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U attune -d attune"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  app:
    build: .
    image: attune:latest
    # Runs the image's CMD, `attune start`: checks the settings, migrates, creates the first
    # admin, serves.
    env_file:
      - .env
    environment:
      # These win over .env: a clinic's server runs in production mode behind the proxy (a
      # trial on a laptop: a docker-compose.override.yml with ATTUNE_MODE: development).
      ATTUNE_MODE: production
      ATTUNE_TLS: proxy
      ATTUNE_DATABASE_URL_FILE: /run/secrets/database_url
      # Two worker processes on PostgreSQL (live updates reach every browser by LISTEN/NOTIFY);
      # docs/deploy.md has the load figures of this configuration.
      ATTUNE_WORKERS: "2"
      ATTUNE_ADMIN_PASSWORD_FILE: /run/secrets/admin_password
      # Only the proxy reaches the app's port (loopback on the host, the compose network).
      ATTUNE_FORWARDED_ALLOW_IPS: "*"
    secrets:
      - database_url
      - admin_password
    depends_on:
      db:
        condition: service_healthy
    ports:
      # Plain HTTP stays on this computer; tablets come in over HTTPS through the proxy.
      - "127.0.0.1:8000:8000"
    volumes:
      - app-data:/var/lib/attune/data
    healthcheck:
      test: ["CMD", "attune", "healthcheck", "--port", "8000"]
      interval: 10s
      timeout: 5s
      start_period: 30s
      retries: 3
    restart: unless-stopped

  proxy:
    image: caddy:2
    profiles:
      - tls
    environment:
      ATTUNE_HOSTNAME: ${ATTUNE_HOSTNAME:-attune.clinic.local}
    volumes:
      - ./deploy/Caddyfile:/etc/caddy/Caddyfile:ro
      - caddy-data:/data
      - caddy-config:/config
    ports:
      - "80:80"
      - "443:443"
    depends_on:
      app:
        condition: service_healthy
    restart: unless-stopped

secrets:
  postgres_password:
    file: ./secrets/postgres_password
  database_url:
    file: ./secrets/database_url
  admin_password:
    file: ./secrets/admin_password

volumes:
  db-data:
  app-data:
  caddy-data:
  caddy-config:
