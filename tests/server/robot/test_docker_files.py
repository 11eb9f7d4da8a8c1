"""What can be checked of docker/ without a Docker engine."""

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()
COMPOSE = (ROOT / "docker" / "compose.yaml").read_text()


def _instructions(name):
    return [line.split(None, 1)[1] for line in DOCKERFILE.splitlines() if line.startswith(name + " ")]


def test_base_image_is_multi_arch_slim_bookworm():
    assert _instructions("FROM") == ["python:3.11-slim-bookworm"]


def test_copy_sources_exist_in_the_repository():
    copies = _instructions("COPY")
    assert copies
    for c in copies:
        *sources, _dest = c.split()
        for src in sources:
            assert (ROOT / src).exists(), f"Dockerfile COPY {src}: not in the repository"


def test_installed_packages_cover_the_distribution():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    for pkg in pyproject["tool"]["setuptools"]["packages"]["find"]["include"]:
        top = pkg.rstrip("*")
        assert f"COPY {top} ./{top}" in DOCKERFILE, f"package {top} is not copied into the image"


def test_commands_use_the_real_console_script():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    m = re.search(r"^CMD \[(.*)\]$", DOCKERFILE, re.M)
    assert m, "no CMD line"
    cmd = m.group(1)
    argv = [a.strip().strip('"') for a in cmd.split(",")]
    assert argv[0] in scripts and argv[1] == "serve"
    for m in re.finditer(r"command: \[(.*)\]", COMPOSE):
        argv = [a.strip().strip('"') for a in m.group(1).split(",")]
        assert argv[0] in scripts and argv[1] == "serve"


def test_servo_subcommands_exist_in_the_cli():
    from server.cli.main import build_parser

    p = build_parser()
    p.parse_args(["servo", "scan", "--port", "/dev/ttyUSB0", "--json"])  # the README's example


def test_ports_are_exposed_and_published():
    exposed = set(_instructions("EXPOSE")[0].split())
    assert exposed == {"8000", "9876", "9877"}  # the dashboard is proxied on 8000 behind the token
    for port in exposed:
        assert f'"{port}:{port}"' in COMPOSE
    assert '"8080:8080"' not in COMPOSE  # viser listens on the container's 127.0.0.1 only


def test_the_container_binds_off_loopback_with_the_token_from_the_environment():
    from server.service.auth import is_loopback

    assert "HEXROAD_SERVICE__HOST=0.0.0.0" in DOCKERFILE and not is_loopback("0.0.0.0")
    m = re.search(r"^\s+HEXROAD_SERVICE__TOKEN: (\S+)", COMPOSE, re.M)
    assert m and m.group(1) == "${HEXROAD_SERVICE__TOKEN:-}", "compose passes the token through"


def test_robot_service_passes_bus_and_camera_and_sim_is_default():
    assert ":/dev/ttyUSB0" in COMPOSE and ":/dev/video0" in COMPOSE
    assert '"--serial", "/dev/ttyUSB0"' in COMPOSE
    assert 'profiles: ["robot"]' in COMPOSE  # so a plain `up` starts only the simulator
    assert "MUJOCO_GL=egl" in DOCKERFILE and "libegl1" in DOCKERFILE


def test_compose_parses_as_yaml():
    yaml = pytest.importorskip("yaml")
    doc = yaml.safe_load(COMPOSE)
    assert set(doc["services"]) == {"sim", "robot"}
    assert doc["services"]["robot"]["profiles"] == ["robot"]
    assert "devices" not in doc["services"]["sim"]
