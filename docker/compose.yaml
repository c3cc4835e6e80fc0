# Two services: the simulator, and a mission runner that flies an example MAVSDK script against it.
#
#     docker compose -f docker/compose.yaml up --build --abort-on-container-exit
#
# Not run on the development machines (no Docker engine there); tests/test_docker.py parses this
# file, checks that the `sitl` command below is a valid invocation (and runs it, shortened, outside
# Docker), and that the ports are the simulator's defaults.
name: quadsitl

services:
  sitl:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: quadsitl:latest
    # `sitl run --mavlink` serves the vehicle (on the ground, embedded autopilot) in real time and
    # answers every peer that writes to its ports. Binding 0.0.0.0 is right here and only here:
    # inside the container it is the compose network, through which the mission runner reaches
    # the simulator; everywhere else the simulator binds 127.0.0.1 (its default). The host side of
    # the published ports below stays on 127.0.0.1.
    command:
      - "run"
      - "hover"
      - "--mavlink"
      - "udpin://0.0.0.0:14540"  # MAVSDK (the mission runner)
      - "--mavlink"
      - "udpin://0.0.0.0:14550"  # ground station
      - "--duration"
      - "900"
      - "--quiet"
    ports:
      - "127.0.0.1:14540:14540/udp"  # MAVSDK from the host
      - "127.0.0.1:14550:14550/udp"  # QGroundControl on the host: add a UDP link to 127.0.0.1:14550
    stop_signal: SIGINT  # Ctrl-C: the run ends cleanly and prints its summary

  mission:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        EXTRA_PIP: "mavsdk-grpc"  # the classic MAVSDK-Python API the example imports (mavsdk >= 4 is the native binding)
    image: quadsitl-mission:latest
    depends_on:
      - sitl
    # The example script takes MAVSDK's system address as its first argument; it sends first to the
    # simulator's MAVSDK port by the service name.
    entrypoint: ["python"]
    command: ["/opt/quadsitl/examples/mavsdk_mission.py", "udpout://sitl:14540"]
