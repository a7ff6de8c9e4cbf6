# The dashboard in a container:
#   docker build -t smc-puma .
#   docker run --rm -p 127.0.0.1:8080:8080 smc-puma    # then open http://127.0.0.1:8080
# Inside the container the server binds 0.0.0.0 so the published port reaches it; the
# -p 127.0.0.1:... above keeps it reachable from this machine only.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    NUMBA_CACHE_DIR=/var/cache/numba

WORKDIR /src
COPY pyproject.toml README.md ./
COPY sims ./sims
COPY app ./app
COPY assets ./assets
RUN pip install . \
    && useradd --system --no-create-home dashboard \
    && mkdir -p "$NUMBA_CACHE_DIR" && chown dashboard "$NUMBA_CACHE_DIR"

# Run from a directory without sources, so the installed package is what is imported.
WORKDIR /srv
USER dashboard
# Compile the simulation kernel once now, not on the first page load.
RUN python -c "import sims; sims.simulate_all(sims.SimulationConfig(duration=0.01, window_start=0.0))"

EXPOSE 8080
CMD ["python", "-m", "app", "--host", "0.0.0.0", "--port", "8080"]
