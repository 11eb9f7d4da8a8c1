# hexroad on the robot's on-board computer. Run from the repository root:
#   docker compose -f docker/compose.yaml up sim                  # the simulated robot (default)
#   docker compose -f docker/compose.yaml --profile robot up robot  # the real PhantomX
# Devices of the real robot (override on the command line or in docker/.env):
#   HEXROAD_SERIAL_DEVICE (default /dev/ttyUSB0), HEXROAD_CAMERA_DEVICE (default /dev/video0)
# Ports: 8000 REST + teleop page + dashboard (/dashboard/), 9876 rerun gRPC, 9877 rerun web viewer.
# Access token (needed off loopback, so here): HEXROAD_SERVICE__TOKEN from the shell or docker/.env;
# unset, the service makes one at each start and prints it in its URLs (docker compose logs sim).

x-hexroad: &hexroad
  image: hexroad:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  restart: unless-stopped
  environment:
    HEXROAD_SERVICE__HOST: 0.0.0.0
    HEXROAD_SERVICE__TOKEN: ${HEXROAD_SERVICE__TOKEN:-}   # empty: generated at start, printed in the log
    MUJOCO_GL: egl
  ports:
    - "8000:8000"   # REST API, teleop page, viser dashboard (/dashboard/, behind the token)
    - "9876:9876"   # rerun gRPC (telemetry stream)
    - "9877:9877"   # rerun web viewer
  volumes:
    - ./data:/opt/hexroad/data   # settings TOML, recordings, trained classifiers

services:
  sim:
    <<: *hexroad
    command: ["hexroad", "serve"]

  robot:
    <<: *hexroad
    profiles: ["robot"]
    # the servo bus and the camera, under fixed names inside the container
    devices:
      - "${HEXROAD_SERIAL_DEVICE:-/dev/ttyUSB0}:/dev/ttyUSB0"
      - "${HEXROAD_CAMERA_DEVICE:-/dev/video0}:/dev/video0"
    group_add:
      - dialout
      - video
    command: ["hexroad", "serve", "--serial", "/dev/ttyUSB0"]
