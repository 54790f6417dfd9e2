# Attune's clinic server: `docker compose up` (docker-compose.yml) runs it with PostgreSQL.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# The server never runs as root: a system account that owns only its data folder.
RUN useradd --system --uid 10001 --user-group --home-dir /var/lib/attune --create-home attune

WORKDIR /opt/attune
COPY pyproject.toml README.md ./
COPY app ./app
COPY migrations ./migrations
COPY frontend ./frontend
# Installed from the repository in place (-e): the migrations and the dashboard are read
# from beside the package, as in a checkout.
RUN pip install -e . && attune --help > /dev/null

ENV ATTUNE_DATA_DIR=/var/lib/attune/data
USER attune
WORKDIR /var/lib/attune
RUN mkdir -p /var/lib/attune/data
VOLUME ["/var/lib/attune/data"]
EXPOSE 8000

HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
    CMD ["attune", "healthcheck", "--port", "8000"]
# Check the settings, migrate, create the first admin, serve (tests/operations/test_startup.py
# runs this very command without Docker).
CMD ["attune", "start", "--host", "0.0.0.0", "--port", "8000"]
