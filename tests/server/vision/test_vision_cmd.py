"""`hexroad detect`, `hexroad calibrate theta|quality`, `hexroad bench vision`."""

import json

import cv2
import numpy as np
import pytest

from perception.vision.synthetic import render, true_theta_deg
from server.cli.main import main


@pytest.fixture
def images(tmp_path):
    paths = []
    for seed in (0, 1):
        sc = render(640, 480, seed=seed)
        p = tmp_path / f"scene{seed}.png"
        cv2.imwrite(str(p), cv2.cvtColor(sc.rgb, cv2.COLOR_RGB2BGR))  # files are BGR on disk
        paths.append(p)
    return paths


def lines(capsys):
    return [json.loads(x) for x in capsys.readouterr().out.splitlines() if x.strip()]


def test_detect_intrinsic_auto_writes_masks_and_json(images, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["detect", *map(str, images), "--method", "intrinsic", "--theta", "auto", "--out", str(out)]) == 0
    rows = lines(capsys)
    assert len(rows) == 2
    for row, p in zip(rows, images):
        for k in ("image", "theta_deg", "path_center_px", "path_length_rows", "omega", "v", "quality"):
            assert k in row
        assert abs(row["theta_deg"] - true_theta_deg()) < 3  # RGB conversion at the boundary
        assert rows[0]["theta_deg"] == rows[1]["theta_deg"]  # one θ over all images
        m = cv2.imread(str(out / f"{p.stem}.png"), cv2.IMREAD_UNCHANGED)
        assert m is not None
        assert m.shape == (480, 640) and set(np.unique(m)) <= {0, 255}
        assert row["path_length_rows"] > 200 and np.isfinite(row["omega"])


def test_detect_colour_and_fixed_theta_tau(images, tmp_path, capsys):
    out = str(tmp_path / "out")
    assert main(["detect", str(images[0]), "--method", "colour", "--out", out]) == 0
    assert lines(capsys)[0]["theta_deg"] is None
    assert (
        main(["detect", str(images[0]), "--method", "intrinsic", "--theta", "150", "--tau", "100", "--out", out]) == 0
    )
    assert lines(capsys)[0]["theta_deg"] == 150.0


def test_detect_refuses_to_overwrite_its_input(images, tmp_path, capsys):
    assert main(["detect", str(images[0]), "--method", "colour", "--out", str(tmp_path)]) == 2
    assert "overwrite an input" in capsys.readouterr().err
    im = cv2.imread(str(images[0]))
    assert im is not None and im.shape == (480, 640, 3)


@pytest.mark.parametrize("kind", ["missing", "empty", "garbage", "grey"])
def test_detect_bad_files_give_one_line_errors(tmp_path, capsys, kind):
    p = tmp_path / "bad.png"
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "garbage":
        p.write_bytes(b"not a png at all")
    elif kind == "grey":
        cv2.imwrite(str(p), np.zeros((10, 10), np.uint8))
    assert main(["detect", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hexroad: error: ") and "bad.png" in err and err.count("\n") == 1


def test_detect_bad_theta_and_tau(images, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["detect", str(images[0]), "--theta", "200", "--out", str(tmp_path)])
    assert main(["detect", str(images[0]), "--theta", "10", "--tau", "300", "--out", str(tmp_path / "o")]) == 2
    assert "--tau" in capsys.readouterr().err


def test_calibrate_theta_json(images, capsys):
    assert main(["calibrate", "theta", *map(str, images), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["entropy"]) == 181
    assert abs(r["theta_deg"] - true_theta_deg()) < 3
    assert r["entropy"][int(r["theta_deg"])] == min(r["entropy"])
    assert main(["calibrate", "theta", str(images[0])]) == 0
    assert abs(float(capsys.readouterr().out) - true_theta_deg()) < 3


def test_calibrate_quality_writes_a_loadable_model(images, tmp_path, capsys):
    from server.vision.facade import load_quality_model

    out = tmp_path / "q.json"
    assert main(["calibrate", "quality", *map(str, images), "--out", str(out)]) == 0
    m = load_quality_model(out)
    assert m.mu_b == pytest.approx(json.loads(capsys.readouterr().out)["mu_b"])


def test_bench_vision_json(capsys):
    assert main(["bench", "vision", "--width", "64", "--height", "48", "--frames", "3", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert set(r["fps"]) == set(r["cpu_fps"]) == {"colour", "intrinsic"} and all(v > 0 for v in r["fps"].values())
    assert {"blur", "invariant", "threshold", "open_contours", "path", "colour_learn", "quality"} <= set(r["stages_ms"])
    assert r["colour_refresh_frames"] == 10
    assert r["calibrate_ms"] > 0 and r["threads"] == 1
