# HeliTune: the service (dashboard, API, 3D view) and, from the same image, Dask workers.
#
#   docker compose up -d                                          # the service, local worker processes
#   docker compose --profile cluster up -d --scale worker=4       # the service on a Dask cluster
#   docker build --build-arg BASE_IMAGE=helitune-base:bookworm .  # another base (README)
#
# The project is installed with the README's own setup command (`make setup`: a virtualenv in
# /app/.venv, `pip install -e .`, then `python -m heli_core.warmup`, which compiles the numba
# kernels into their on-disk cache), so the image runs what a developer runs and its first
# simulation does not wait for a compile. The development extras (tests, browser) stay out.
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}

LABEL org.opencontainers.image.title="helitune"

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1

# make (unless the base has it), the app user, and its folders: /app (the project, its
# virtualenv and numba's cache) and /data (the SQLite volume), both owned by that user
RUN if ! command -v make >/dev/null; then \
        apt-get update && apt-get install -y --no-install-recommends make && rm -rf /var/lib/apt/lists/*; \
    fi \
 && useradd --create-home --uid 1000 helitune \
 && mkdir /app /data && chown helitune:helitune /app /data

WORKDIR /app
USER helitune

# the dependencies first, in a layer of their own: rebuilt only when pyproject.toml changes
COPY --chown=helitune:helitune pyproject.toml Makefile README.md ./
RUN mkdir heli_core backend && touch heli_core/__init__.py backend/__init__.py \
 && make install PYTHON=python3 EXTRAS=

# the numerics, and its kernels compiled and cached (make setup runs heli_core.warmup): a layer
# that a change outside heli_core/ leaves cached (numba's cache checks the sources' mtimes, so
# nothing copied later may touch heli_core/)
COPY --chown=helitune:helitune heli_core ./heli_core
RUN make setup PYTHON=python3 EXTRAS=

# the service and the dashboard
COPY --chown=helitune:helitune backend ./backend
COPY --chown=helitune:helitune frontend ./frontend

ENV PATH=/app/.venv/bin:$PATH \
    HELITUNE_DATABASE=/data/helitune.sqlite3 \
    HELITUNE_HOST=0.0.0.0

VOLUME ["/data"]
EXPOSE 8000 8786 8787
# (viser listens on 127.0.0.1 inside and answers only the service: the 3D view is the service's /viewer/)
HEALTHCHECK --interval=10s --timeout=6s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=5)"]
CMD ["helitune", "serve", "--host", "0.0.0.0"]
