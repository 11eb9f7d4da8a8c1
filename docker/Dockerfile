# hexroad on the robot's on-board computer (arm64, e.g. Raspberry Pi 4/5 or Jetson; or amd64).
# Build from the repository root:  docker build -f docker/Dockerfile -t hexroad .
# Multi-arch:  docker buildx build --platform linux/arm64,linux/amd64 -f docker/Dockerfile -t hexroad .
FROM python:3.11-slim-bookworm

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MUJOCO_GL=egl \
    HEXROAD_SERVICE__HOST=0.0.0.0

# Mesa EGL for MuJoCo's offscreen renderer (the simulator and its camera); libglib for OpenCV;
# udev-less V4L2 and serial need nothing beyond the kernel devices passed in by compose.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libglib2.0-0 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/hexroad

# Pinned dependencies first (a layer that survives code changes); the test-only tools are left out.
COPY requirements.lock ./
RUN grep -v -E '^(pytest|pytest-timeout|pytest-xdist|execnet|playwright|schemathesis|hypothesis|hypothesis-graphql|graphql-core|harfile|jsonschema_rs|pyrate-limiter|sortedcontainers|Werkzeug|MarkupSafe|ruff|mypy|mypy_extensions|librt|ast-serialize|pathspec)==' requirements.lock > /tmp/runtime.lock \
 && pip install -r /tmp/runtime.lock

COPY pyproject.toml README.md ./
COPY server ./server
COPY control ./control
COPY perception ./perception
COPY web ./web
RUN pip install --no-deps .

# 8000 REST (FastAPI), the teleop page and the dashboard (/dashboard/, viser proxied), 9876 rerun gRPC,
# 9877 rerun web viewer. Bound to 0.0.0.0, the service needs its token (HEXROAD_SERVICE__TOKEN; unset:
# one is generated and printed in the URLs of the log); viser itself listens on the container's 127.0.0.1.
EXPOSE 8000 9876 9877

# No device given: the embedded simulator. The real robot: `hexroad serve --serial /dev/ttyUSB0`
# (docker/compose.yaml, service "robot").
CMD ["hexroad", "serve"]
