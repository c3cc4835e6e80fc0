# A Dask cluster of containers running a sweep: one scheduler, N workers, and the sweep itself.
#
#     docker compose -f docker/compose.sweep.yaml up --build --scale worker=4 --abort-on-container-exit sweep
#
# The sweep writes its table and figures into examples/sweeps/payload_capacity_results/ on the host
# (the folder is mounted; the containers run as uid 1000: the folder must be writable by it). To use
# workers on other machines, start `dask worker tcp://HOST:8786 --nworkers -1 --nthreads 1` there
# from the same image (or any quadsitl install of the same version with the `sweep` extra) and publish
# the scheduler port to the network instead of 127.0.0.1.
#
# Not run on the development machines (no Docker engine there); tests/test_docker.py parses this
# file and checks that the `sitl sweep` command below is a valid invocation.
name: quadsitl-sweep

x-image: &image
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      EXTRA_PIP: "dask[distributed] pyarrow matplotlib"  # the `sweep` extra of pyproject.toml
  image: quadsitl-sweep:latest

services:
  scheduler:
    <<: *image
    entrypoint: ["dask"]
    # 0.0.0.0 inside the container is the compose network the workers reach it by; the host side of
    # the published port stays on 127.0.0.1
    command: ["scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
    ports:
      - "127.0.0.1:8786:8786"

  worker:
    <<: *image
    depends_on:
      - scheduler
    entrypoint: ["dask"]
    # one single-threaded worker process per core of the container (a flight holds the GIL)
    command: ["worker", "tcp://scheduler:8786", "--nworkers", "-1", "--nthreads", "1"]

  sweep:
    <<: *image
    depends_on:
      - worker
    volumes:
      - "../examples/sweeps:/home/sitl/sweeps"
    entrypoint: ["sitl"]
    command:
      - "sweep"
      - "/home/sitl/sweeps/payload_capacity.toml"
      - "--scheduler"
      - "tcp://scheduler:8786"
