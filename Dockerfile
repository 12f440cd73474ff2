# covtrack images, built from wheels made on the host, so the build needs no network:
#   make images                  (tools/docker-images.sh: wheels, a local Debian base, both images)
#   docker build --target robot      --build-arg BASE=python:3.11-slim -t covtrack-robot .
#   docker build --target supervisor --build-arg BASE=python:3.11-slim -t covtrack-supervisor .
# build/wheels holds every dependency's wheel and two requirement lists, build/wheel-covtrack
# covtrack's own wheel (tools/docker-images.sh).
#   robot:      pip install covtrack               (router, agents, targets)
#   supervisor: pip install 'covtrack[supervisor]' (adds rerun-sdk, matplotlib, shapely, networkx)
# BASE is any image with python3 >= 3.11 and its venv module: python:3.11-slim with a registry,
# covtrack-base:bookworm (tools/docker-base.sh: debootstrap, no registry) without one.
ARG BASE=python:3.11-slim

FROM ${BASE} AS base
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg \
    MPLCONFIGDIR=/tmp/matplotlib \
    XDG_CACHE_HOME=/tmp/cache \
    PATH=/opt/covtrack/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
# Not root. docker-compose.yml runs the supervisor as ${COVTRACK_UID:-1000} so that the files
# it writes into the bind-mounted ./runs belong to you.
RUN useradd --uid 1000 --create-home covtrack \
    && mkdir -p /covtrack/runs /covtrack/scenarios \
    && chown covtrack /covtrack/runs
WORKDIR /covtrack

# The venv is made in a stage of its own: the wheels never reach the final images. A venv (not
# the system site-packages) also works on a Debian base that refuses `pip install` (PEP 668).
# The dependencies first, from the lists tools/docker-images.sh writes (pyproject.toml's), then
# covtrack alone: a change to covtrack's code rebuilds only that last layer.
FROM base AS venv-robot
COPY build/wheels /wheels
RUN python3 -m venv /opt/covtrack \
    && /opt/covtrack/bin/pip install --no-index --find-links /wheels -r /wheels/requirements-robot.txt
COPY build/wheel-covtrack /wheel-covtrack
RUN /opt/covtrack/bin/pip install --no-index --no-deps /wheel-covtrack/covtrack-*.whl

FROM base AS robot
COPY --from=venv-robot /opt/covtrack /opt/covtrack
COPY scenarios ./scenarios
USER covtrack
EXPOSE 7447
ENTRYPOINT ["covtrack"]
CMD ["--help"]

FROM base AS venv-supervisor
COPY build/wheels /wheels
RUN python3 -m venv /opt/covtrack \
    && /opt/covtrack/bin/pip install --no-index --find-links /wheels \
        -r /wheels/requirements-supervisor.txt
COPY build/wheel-covtrack /wheel-covtrack
RUN /opt/covtrack/bin/pip install --no-index --no-deps /wheel-covtrack/covtrack-*.whl

FROM base AS supervisor
COPY --from=venv-supervisor /opt/covtrack /opt/covtrack
COPY scenarios ./scenarios
USER covtrack
ENTRYPOINT ["covtrack"]
CMD ["--help"]
