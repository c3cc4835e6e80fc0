# syntax=docker/dockerfile:1
# quadsitl: the simulator as a container. Build from the repository root:
#
#     docker build -f docker/Dockerfile -t quadsitl .
#     docker run --rm quadsitl scenarios
#     docker run --rm quadsitl run hover --duration 60     # the scenario alone, summary at the end
#
# Serving MAVLink to other containers (the mission runner) is in docker/compose.yaml.
#
# Not built on the development machines (no Docker engine there); tests/test_docker.py checks what
# it can without one: the install steps below are the README's, the default command is a valid
# `sitl` invocation, the exposed ports are the simulator's defaults.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# Extra pip packages on top of the simulator, e.g. "mavsdk-grpc" for the mission runner of compose.yaml.
ARG EXTRA_PIP=""

RUN useradd --create-home --uid 1000 --shell /usr/sbin/nologin sitl

WORKDIR /opt/quadsitl
COPY . .
# The README's install, word for word (tests/test_docker.py compares them).
RUN python3 -m venv .venv && .venv/bin/pip install -e .
RUN if [ -n "$EXTRA_PIP" ]; then .venv/bin/pip install $EXTRA_PIP; fi

ENV PATH=/opt/quadsitl/.venv/bin:$PATH \
    NUMBA_CACHE_DIR=/home/sitl/.cache/numba

USER sitl
WORKDIR /home/sitl
# Compile the physics kernel once now (numba's cache), so that a container starts in about a second.
RUN sitl run --duration 0.1 --quiet

# MAVLink: 14540/udp MAVSDK (offboard API), 14550/udp ground station; 4560/tcp PX4 SITL backend.
EXPOSE 14540/udp 14550/udp 4560/tcp

ENTRYPOINT ["sitl"]
CMD ["run"]
