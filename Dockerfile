# covtrack: one image for every process of a run (router, supervisor, agents, targets).
#   docker build -t covtrack:latest .      (or: docker compose build)
#   docker run --rm covtrack:latest run scenarios/base.toml --centralized --rerun off
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg \
    MPLCONFIGDIR=/tmp/matplotlib \
    XDG_CACHE_HOME=/tmp/cache

WORKDIR /app

# Dependencies first (from pyproject.toml), so editing the code does not reinstall them.
COPY pyproject.toml README.md ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" > /tmp/requirements.txt \
    && pip install -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt

COPY common ./common
COPY agent ./agent
COPY target ./target
COPY supervisor ./supervisor
RUN pip install . && rm -rf build ./*.egg-info

COPY scenarios ./scenarios

# Not root. docker-compose.yml runs the supervisor as ${COVTRACK_UID:-1000} so that the files
# it writes into the bind-mounted ./runs belong to you.
RUN useradd --uid 1000 --create-home covtrack \
    && mkdir -p /covtrack/runs /covtrack/scenarios \
    && chown covtrack /covtrack/runs
USER covtrack

EXPOSE 7447
ENTRYPOINT ["covtrack"]
CMD ["--help"]
