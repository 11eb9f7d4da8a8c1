"""The shared road photographs' ground truth (MANIFEST.md classes) and `hexroad bench photos`'s errors."""

import cv2
import numpy as np
import pytest

from perception.iou import iou_lower_half
from server.cli.main import main
from server.vision.photos import ground_truth, road_images, roads_dir

INDEX = "file,role,mask,shadow\n"


def dataset(tmp_path):
    (tmp_path / "camvid").mkdir()
    (tmp_path / "rugd").mkdir()
    cam = np.full((4, 4), 5, np.uint8)  # tree
    cam[2:, :2] = 3  # road
    cam[2:, 3] = 4  # pavement
    cv2.imwrite(str(tmp_path / "camvid" / "m.png"), cam)
    rugd = np.zeros((4, 4, 3), np.uint8)
    rugd[3, :] = (255, 128, 0)  # gravel (RGB)
    rugd[2, :] = (153, 76, 0)  # mulch: not a path
    cv2.imwrite(str(tmp_path / "rugd" / "m.png"), cv2.cvtColor(rugd, cv2.COLOR_RGB2BGR))
    (tmp_path / "index.csv").write_text(
        INDEX
        + "camvid/a.png,image,camvid/m.png,cast shadows on road (auto-flagged)\n"
        + "camvid/m.png,mask,,\n"
        + "rugd/b.png,image,rugd/m.png,no (diffuse light)\n"
        + "wvn/c.png,image,,no\n"
    )
    return tmp_path


def test_images_with_a_mask_and_their_path_pixels_by_the_manifest_classes(tmp_path):
    imgs = road_images(dataset(tmp_path))
    assert [(r.name, r.source, r.shadowed) for r in imgs] == [("a", "camvid", True), ("b", "rugd", False)]
    cam, rugd = (ground_truth(r) for r in imgs)
    assert cam.tolist() == [[False] * 4, [False] * 4, [True, True, False, True], [True, True, False, True]]
    assert rugd.tolist() == [[False] * 4, [False] * 4, [False] * 4, [True] * 4]


def test_iou_of_the_lower_half_and_none_without_road_there():
    truth = np.zeros((4, 4), bool)
    truth[2:, :2] = True
    pred = np.zeros((4, 4), np.uint8)
    pred[2:, 1:3] = 255
    pred[0, :] = 255  # the upper half does not count
    assert iou_lower_half(pred, truth) == pytest.approx(2 / 6)
    assert iou_lower_half(pred, np.zeros((4, 4), bool)) is None
    with pytest.raises(ValueError, match="mask shapes differ"):
        iou_lower_half(pred, np.zeros((2, 4), bool))


def test_a_missing_folder_or_mask_is_named(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("HEXROAD_ROADS_DIR", raising=False)
    assert main(["bench", "photos", "--roads", str(tmp_path / "none"), "--json"]) == 2
    assert f"{tmp_path / 'none'}: no index.csv of the shared road photographs" in capsys.readouterr().err
    monkeypatch.setenv("HEXROAD_ROADS_DIR", str(tmp_path))
    with pytest.raises(OSError, match=r"no index\.csv"):
        roads_dir()
    d = dataset(tmp_path)
    (d / "camvid" / "m.png").unlink()
    with pytest.raises(OSError, match=r"m\.png: cannot read the mask"):
        ground_truth(road_images(d)[0])
