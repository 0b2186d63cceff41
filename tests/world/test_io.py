"""Specs for map file formats: ROS map_server, GND colour legends, and the native format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from mtgnav.world.classes import PROFILES, Cls
from mtgnav.world.grid import MapError, SemanticMap
from mtgnav.world.io import (
    GND_LEGEND,
    load_gnd_map,
    load_map,
    load_ros_map,
    load_semantic_map,
    save_gnd_map,
    save_ros_map,
    save_semantic_map,
)

H, W = 20, 30
ORIGIN = (12.5, -3.25)
RES = 0.25
ROS_META = {
    "image": "m.pgm",
    "resolution": 0.05,
    "origin": [1.0, 2.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}


@pytest.fixture
def demo() -> SemanticMap:
    """20x30 map with every class, a non-zero origin and distinctive cells in the west corners."""
    classes = np.full((H, W), int(Cls.SIDEWALK), dtype=np.uint8)
    classes[5:9, 3:25] = Cls.ROAD
    classes[12:18, 2:10] = Cls.BUILDING
    classes[10:12, :] = Cls.GRASS
    for k, c in enumerate(Cls):
        classes[1, 10 + k] = c
    classes[H - 1, 0] = Cls.WATER  # north-west corner: image top-left
    classes[0, 0] = Cls.TREE  # south-west corner: image bottom-left
    return SemanticMap(classes, RES, ORIGIN, "demo")


def _write_png(path: Path, pixels: np.ndarray) -> Path:
    Image.fromarray(pixels).save(path)
    return path


def _write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# ----------------------------------------------------------------------------- native


def test_native_round_trip_is_exact_and_image_is_north_up(tmp_path, demo):
    save_semantic_map(demo, tmp_path / "campus.yaml")
    back = load_semantic_map(tmp_path / "campus.yaml")
    np.testing.assert_array_equal(back.classes, demo.classes)
    assert (back.resolution, back.origin, back.name) == (RES, ORIGIN, "demo")

    with Image.open(tmp_path / "campus.png") as im:
        assert (im.format, im.mode, im.size) == ("PNG", "L", (W, H))
        assert im.getpixel((0, 0)) == Cls.WATER  # top-left of the image is north-west
        assert im.getpixel((0, H - 1)) == Cls.TREE
    meta = yaml.safe_load((tmp_path / "campus.yaml").read_text())
    assert meta["format"] == "mtgnav-semantic-map" and meta["version"] == 1
    assert meta["shape"] == [H, W] and meta["classes"][5] == "building"
    assert back.lookup(np.array([ORIGIN[0] + 0.1, ORIGIN[1] + H * RES - 0.1])) == Cls.WATER


def test_native_save_replaces_atomically(tmp_path, demo):
    save_semantic_map(demo, tmp_path / "m.yaml")
    other = SemanticMap(np.full((4, 6), int(Cls.GRASS), np.uint8), 0.5, (1.0, 2.0), "other")
    save_semantic_map(other, tmp_path / "m.yaml")
    back = load_semantic_map(tmp_path / "m.yaml")
    np.testing.assert_array_equal(back.classes, other.classes)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png", "m.yaml"]


def test_native_classes_are_matched_by_name(tmp_path, demo):
    save_semantic_map(demo, tmp_path / "m.yaml")
    meta = yaml.safe_load((tmp_path / "m.yaml").read_text())
    # A file with another numbering: 1 is grass and 3 sidewalk there.
    meta |= {"classes": {0: "unknown", 1: "grass", 3: "sidewalk"}, "shape": [2, 2]}
    _write_yaml(tmp_path / "m.yaml", meta)
    _write_png(tmp_path / "m.png", np.array([[1, 3], [0, 1]], np.uint8))
    back = load_semantic_map(tmp_path / "m.yaml")
    expected = [[Cls.UNKNOWN, Cls.GRASS], [Cls.GRASS, Cls.SIDEWALK]]
    np.testing.assert_array_equal(back.classes, expected)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"shape": [H + 1, W]}, "does not match image shape"),
        ({"shape": "20x30"}, "shape must be"),
        ({"format": "other"}, "format"),
        ({"version": 2}, "version"),
        ({"resolution": -0.1}, "resolution must be positive"),
        ({"resolution": "0.1"}, "resolution must be a finite number"),
        ({"origin": [1.0]}, "origin must be"),
        ({"classes": {0: "unknown"}}, "missing from the classes table"),
        ({"classes": {0: "lava"}}, "unknown class name"),
        ({"image": "gone.png"}, "gone.png does not exist"),
        ({"classes": None}, "classes must be a mapping"),
    ],
)
def test_native_bad_yaml(tmp_path, demo, change, message):
    save_semantic_map(demo, tmp_path / "bad.yaml")
    meta = yaml.safe_load((tmp_path / "bad.yaml").read_text()) | change
    _write_yaml(tmp_path / "bad.yaml", meta)
    before = _snapshot(tmp_path)
    with pytest.raises(MapError, match=message) as e:
        load_semantic_map(tmp_path / "bad.yaml")
    assert "bad.yaml" in str(e.value)
    assert _snapshot(tmp_path) == before


def test_native_missing_key_and_wrong_image_mode(tmp_path, demo):
    save_semantic_map(demo, tmp_path / "m.yaml")
    meta = yaml.safe_load((tmp_path / "m.yaml").read_text())
    _write_yaml(tmp_path / "k.yaml", {k: v for k, v in meta.items() if k != "origin"})
    with pytest.raises(MapError, match=r"k\.yaml.*missing required key.*origin"):
        load_semantic_map(tmp_path / "k.yaml")
    _write_png(tmp_path / "m.png", np.zeros((H, W, 3), np.uint8))
    with pytest.raises(MapError, match=r"m\.png.*8-bit grayscale"):
        load_semantic_map(tmp_path / "m.yaml")


# ----------------------------------------------------------------------------- ROS


def test_ros_round_trip_keeps_profile_traversability(tmp_path, demo):
    save_ros_map(demo, tmp_path / "ros.yaml", profile="offroad")
    raw = (tmp_path / "ros.pgm").read_bytes()
    assert raw.startswith(b"P5")
    with Image.open(tmp_path / "ros.pgm") as im:
        grey = np.array(im)
    assert grey[0, 0] == 0 and grey[H - 1, 0] == 0  # water and tree: occupied
    assert grey[H - 1 - 10, 5] == 254  # grass row is free for offroad
    assert grey[H - 1 - 1, 10 + Cls.UNKNOWN] == 205
    meta = yaml.safe_load((tmp_path / "ros.yaml").read_text())
    assert meta["image"] == "ros.pgm" and meta["origin"] == [*ORIGIN, 0.0]

    back = load_ros_map(tmp_path / "ros.yaml")
    assert (back.resolution, back.origin, back.shape) == (RES, ORIGIN, (H, W))
    np.testing.assert_array_equal(back.traversable("offroad"), demo.traversable("offroad"))
    np.testing.assert_array_equal(back.classes == Cls.UNKNOWN, demo.classes == Cls.UNKNOWN)
    assert set(np.unique(back.classes)) == {Cls.UNKNOWN, Cls.SIDEWALK, Cls.BUILDING}


# Pixel values with their occupancy p = (255 - v) / 255: 1.0, 0.80, 0.61 (between), 0.41, 0.22,
# 0.19608 (not < 0.196: unknown), 0.098, 0.004, 0.0.
VALUES = np.array([0, 50, 100, 150, 200, 205, 230, 254, 255], np.uint8)
B, U, S = int(Cls.BUILDING), int(Cls.UNKNOWN), int(Cls.SIDEWALK)


@pytest.mark.parametrize(
    "negate, mode, expected",
    [
        (0, "trinary", [B, B, U, U, U, U, S, S, S]),
        (0, "scale", [B, B, U, U, U, U, S, S, S]),
        (1, "trinary", [S, U, U, U, B, B, B, B, B]),  # p = v / 255; 50 / 255 is not < 0.196
    ],
)
def test_ros_thresholds_and_negate(tmp_path, negate, mode, expected):
    Image.fromarray(np.stack([VALUES, VALUES])).save(tmp_path / "m.pgm")
    _write_yaml(tmp_path / "m.yaml", ROS_META | {"negate": negate, "mode": mode})
    m = load_ros_map(tmp_path / "m.yaml")
    np.testing.assert_array_equal(m.classes, [expected, expected])
    assert (m.resolution, m.origin, m.name) == (0.05, (1.0, 2.0), "m")


def test_ros_thresholds_are_strict(tmp_path):
    # p = 0.2 and 0.6 exactly equal the thresholds: neither free nor occupied.
    row = np.array([205, 204, 102, 101], np.uint8)
    Image.fromarray(np.stack([row, row])).save(tmp_path / "m.pgm")
    _write_yaml(tmp_path / "m.yaml", ROS_META | {"free_thresh": 0.2, "occupied_thresh": 0.6})
    np.testing.assert_array_equal(load_ros_map(tmp_path / "m.yaml").classes[0], [S, U, U, B])


def test_ros_configurable_classes_rgb_average_alpha_and_flip(tmp_path):
    rgba = np.zeros((2, 3, 4), np.uint8)
    rgba[..., 3] = 255
    rgba[0] = [(255, 255, 255, 255), (255, 255, 255, 0), (255, 255, 0, 255)]  # top row
    rgba[1] = [(0, 0, 0, 255), (255, 0, 0, 255), (254, 254, 254, 255)]
    _write_png(tmp_path / "m.png", rgba)
    _write_yaml(tmp_path / "m.yaml", ROS_META | {"image": "m.png"})
    m = load_ros_map(tmp_path / "m.yaml", occupied_class=Cls.TREE, free_class=Cls.GRASS)
    # Map row 0 is the image's bottom row. Red averages to 85 (p = 0.67, occupied), yellow to
    # 170 (p = 0.33, unknown); transparent white is unknown.
    np.testing.assert_array_equal(
        m.classes, [[Cls.TREE, Cls.TREE, Cls.GRASS], [Cls.GRASS, Cls.UNKNOWN, Cls.UNKNOWN]]
    )


@pytest.mark.parametrize(
    "change, message",
    [
        ({"origin": [0.0, 0.0, 0.3]}, "yaw"),
        ({"origin": "0 0 0"}, "origin must be"),
        ({"mode": "raw"}, "mode 'raw' is not supported"),
        ({"resolution": -1}, "resolution must be positive"),
        ({"resolution": None}, "resolution must be a finite number"),
        ({"occupied_thresh": 1.5}, r"thresholds must lie in \[0, 1\]"),
        ({"free_thresh": -0.1}, r"thresholds must lie in \[0, 1\]"),
        ({"free_thresh": 0.7}, "must be below occupied_thresh"),
        ({"negate": 2}, "negate must be 0 or 1"),
        ({"image": "nowhere.pgm"}, "nowhere.pgm does not exist"),
        ({"image": 3}, "image must be a file name"),
    ],
)
def test_ros_bad_yaml(tmp_path, change, message):
    Image.fromarray(np.stack([VALUES, VALUES])).save(tmp_path / "m.pgm")
    _write_yaml(tmp_path / "bad.yaml", ROS_META | change)
    with pytest.raises(MapError, match=message) as e:
        load_ros_map(tmp_path / "bad.yaml")
    assert "bad.yaml" in str(e.value)


def test_ros_missing_keys(tmp_path):
    _write_yaml(tmp_path / "bad.yaml", {"image": "m.pgm", "resolution": 0.1})
    with pytest.raises(MapError, match=r"bad\.yaml: missing required key.*origin.*negate"):
        load_ros_map(tmp_path / "bad.yaml")


# ----------------------------------------------------------------------------- GND


def _legend_image() -> np.ndarray:
    """(3, 4, 4) RGBA image: exact, anti-aliased and transparent legend colours, top row first."""
    return np.array(
        [
            [(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255), (255, 255, 0, 255)],
            [(255, 255, 255, 255), (0, 0, 0, 255), (250, 5, 5, 255), (200, 200, 200, 255)],
            [(255, 255, 255, 0), (20, 235, 30, 128), (10, 10, 240, 255), (245, 240, 20, 255)],
        ],
        dtype=np.uint8,
    )


def test_gnd_legend_antialiasing_and_transparency(tmp_path):
    _write_png(tmp_path / "campus.png", _legend_image())
    m = load_gnd_map(tmp_path / "campus.png", resolution=0.5, origin=(3.0, 4.0))
    top_first = [
        [Cls.BUILDING, Cls.GRASS, Cls.ROAD, Cls.CURB],
        [Cls.SIDEWALK, Cls.UNKNOWN, Cls.BUILDING, Cls.SIDEWALK],
        [Cls.UNKNOWN, Cls.GRASS, Cls.ROAD, Cls.CURB],
    ]
    np.testing.assert_array_equal(m.classes, np.flipud(np.array(top_first, np.uint8)))
    assert (m.resolution, m.origin, m.name) == (0.5, (3.0, 4.0), "campus")


def test_gnd_edge_blends_take_an_end_colour_not_a_third(tmp_path):
    # Near-midpoint white/grass blends: nearest legend colour would be yellow (curb).
    blend = np.array([[(130, 255, 126), (126, 255, 130)], [(128, 255, 128), (255, 128, 0)]])
    _write_png(tmp_path / "edge.png", blend.astype(np.uint8))
    m = load_gnd_map(tmp_path / "edge.png", resolution=1.0)
    assert set(m.classes[1].tolist()) <= {Cls.SIDEWALK, Cls.GRASS}
    assert m.classes[1, 0] in (Cls.SIDEWALK, Cls.GRASS)
    assert m.classes[0, 1] in (Cls.BUILDING, Cls.CURB)  # red/yellow blend


def test_gnd_unknown_colour_is_reported(tmp_path):
    img = _legend_image()[..., :3].copy()
    img[1, 2] = (255, 0, 255)  # magenta
    img[2, 3] = (0, 250, 250)  # cyan
    _write_png(tmp_path / "wrong.png", img)
    with pytest.raises(MapError, match="unknown colour") as e:
        load_gnd_map(tmp_path / "wrong.png", resolution=0.5)
    msg = str(e.value)
    assert "wrong.png" in msg and "2 pixel(s)" in msg
    assert "(255, 0, 255)" in msg and "x=2, y=1" in msg
    with pytest.raises(MapError, match="1 pixel"):
        load_gnd_map(tmp_path / "wrong.png", resolution=0.5, tolerance=178)


def test_gnd_tolerance_and_custom_legend(tmp_path):
    _write_png(tmp_path / "c.png", _legend_image())
    with pytest.raises(MapError, match="unknown colour"):
        load_gnd_map(tmp_path / "c.png", resolution=1.0, tolerance=5)
    legend = {(255, 0, 0): Cls.TREE, (0, 255, 0): Cls.GRASS, (0, 0, 255): Cls.WATER}
    legend |= {(255, 255, 0): Cls.BUSH, (255, 255, 255): Cls.CROSSWALK, (0, 0, 0): Cls.UNKNOWN}
    m = load_gnd_map(tmp_path / "c.png", resolution=1.0, legend=legend)
    assert m.classes[2, 0] == Cls.TREE and m.classes[2, 2] == Cls.WATER
    assert m.classes[1, 0] == Cls.CROSSWALK


def test_gnd_round_trip(tmp_path, demo):
    legend_only = demo.classes.copy()
    legend_only[~np.isin(legend_only, list(GND_LEGEND.values()))] = Cls.SIDEWALK
    exact = SemanticMap(legend_only, RES, ORIGIN, "gnd")
    save_gnd_map(exact, tmp_path / "g.png")
    with Image.open(tmp_path / "g.png") as im:
        assert im.mode == "RGB" and im.getpixel((10, H - 1 - 5)) == (0, 0, 255)  # road
    back = load_gnd_map(tmp_path / "g.png", RES, ORIGIN)
    np.testing.assert_array_equal(back.classes, exact.classes)

    save_gnd_map(demo, tmp_path / "folded.png")  # water, tree, bush, crosswalk are folded
    folded = load_gnd_map(tmp_path / "folded.png", RES, ORIGIN)
    for profile in PROFILES:
        np.testing.assert_array_equal(folded.traversable(profile), demo.traversable(profile))


def test_gnd_save_refuses_unrepresentable_class_and_keeps_old_file(tmp_path, demo):
    path = _write_png(tmp_path / "keep.png", _legend_image())
    before = path.read_bytes()
    with pytest.raises(MapError, match=r"keep\.png.*no colour for class"):
        save_gnd_map(demo, path, legend={(255, 255, 255): Cls.SIDEWALK})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.png"]


def test_gnd_bad_resolution_and_grayscale_input(tmp_path):
    _write_png(tmp_path / "g.png", np.array([[0, 255], [255, 200]], np.uint8))
    with pytest.raises(MapError, match=r"g\.png: resolution must be positive"):
        load_gnd_map(tmp_path / "g.png", resolution=0)
    m = load_gnd_map(tmp_path / "g.png", resolution=1.0)
    np.testing.assert_array_equal(m.classes, [[S, S], [U, S]])


# ----------------------------------------------------------------------------- dispatch


def test_load_map_dispatches_on_content(tmp_path, demo):
    save_semantic_map(demo, tmp_path / "native.yaml")
    save_ros_map(demo, tmp_path / "ros.yaml")
    save_gnd_map(demo, tmp_path / "gnd.png")
    (tmp_path / "native.txt").write_bytes((tmp_path / "native.yaml").read_bytes())

    np.testing.assert_array_equal(load_map(tmp_path / "native.yaml").classes, demo.classes)
    np.testing.assert_array_equal(load_map(tmp_path / "native.png").classes, demo.classes)
    ros = load_map(tmp_path / "ros.yaml")
    np.testing.assert_array_equal(ros.traversable(), demo.traversable())
    gnd = load_map(tmp_path / "gnd.png", resolution=RES, origin=ORIGIN)
    np.testing.assert_array_equal(gnd.traversable("legged"), demo.traversable("legged"))
    np.testing.assert_array_equal(load_map(tmp_path / "native.txt").classes, demo.classes)


def test_load_map_errors(tmp_path, demo):
    save_gnd_map(demo, tmp_path / "gnd.png")
    with pytest.raises(MapError, match=r"gnd\.png.*pass resolution="):
        load_map(tmp_path / "gnd.png")
    _write_yaml(tmp_path / "other.yaml", {"format": "someone-else", "image": "x.png"})
    with pytest.raises(MapError, match=r"other\.yaml: unknown map format"):
        load_map(tmp_path / "other.yaml")
    _write_yaml(tmp_path / "plain.yaml", {"a": 1})
    with pytest.raises(MapError, match=r"plain\.yaml: not a map file"):
        load_map(tmp_path / "plain.yaml")


def test_require_profile(tmp_path):
    walls = SemanticMap(np.full((3, 3), int(Cls.BUILDING), np.uint8), 0.1, (0.0, 0.0), "walls")
    save_semantic_map(walls, tmp_path / "walls.yaml")
    save_ros_map(walls, tmp_path / "rwalls.yaml")
    save_gnd_map(walls, tmp_path / "gwalls.png")
    assert load_map(tmp_path / "walls.yaml").shape == (3, 3)
    for path, kw in [("walls.yaml", {}), ("rwalls.yaml", {}), ("gwalls.png", {"resolution": 1})]:
        with pytest.raises(MapError, match="no traversable cell") as e:
            load_map(tmp_path / path, require_profile="sidewalk", **kw)
        assert path in str(e.value)


@pytest.mark.parametrize(
    "loader, name",
    [
        (load_map, "absent.yaml"),
        (load_semantic_map, "absent.yaml"),
        (load_ros_map, "absent.yaml"),
        (lambda p: load_gnd_map(p, resolution=0.1), "absent.png"),
    ],
    ids=["load_map", "native", "ros", "gnd"],
)
def test_missing_file(tmp_path, loader, name):
    with pytest.raises(MapError, match=rf"{name}: no such"):
        loader(tmp_path / name)


def test_corrupt_files(tmp_path, demo):
    rng = np.random.default_rng(0)
    junk = rng.integers(0, 256, 512, dtype=np.uint8).tobytes()
    (tmp_path / "junk.png").write_bytes(junk)
    with pytest.raises(MapError, match=r"junk\.png: cannot read image"):
        load_gnd_map(tmp_path / "junk.png", resolution=0.1)
    (tmp_path / "trunc.png").write_bytes(b"\x89PNG\r\n\x1a\n" + junk)
    with pytest.raises(MapError, match=r"trunc\.png"):
        load_map(tmp_path / "trunc.png", resolution=0.1)

    _write_yaml(tmp_path / "ros.yaml", ROS_META | {"image": "junk.png"})
    with pytest.raises(MapError, match=r"junk\.png: cannot read image"):
        load_ros_map(tmp_path / "ros.yaml")
    save_semantic_map(demo, tmp_path / "nat.yaml")
    (tmp_path / "nat.png").write_bytes((tmp_path / "nat.png").read_bytes()[:100])
    with pytest.raises(MapError, match=r"nat\.png: cannot read image"):
        load_semantic_map(tmp_path / "nat.yaml")

    (tmp_path / "broken.yaml").write_text("image: [1, 2\nresolution: 0.1\n")
    with pytest.raises(MapError, match=r"broken\.yaml: not valid YAML"):
        load_map(tmp_path / "broken.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(MapError, match=r"list\.yaml: expected a YAML mapping"):
        load_ros_map(tmp_path / "list.yaml")
    (tmp_path / "binary.yaml").write_bytes(junk)
    with pytest.raises(MapError, match=r"binary\.yaml"):
        load_map(tmp_path / "binary.yaml")


def test_tiny_image_is_a_map_error_naming_the_file(tmp_path):
    _write_png(tmp_path / "line.png", np.full((1, 5, 3), 255, np.uint8))
    with pytest.raises(MapError, match=r"line\.png: .*at least 2x2"):
        load_gnd_map(tmp_path / "line.png", resolution=0.1)


def test_save_needs_yaml_suffix(tmp_path, demo):
    with pytest.raises(MapError, match=r"m\.png: .*must end in \.yaml"):
        save_semantic_map(demo, tmp_path / "m.png")
    assert list(tmp_path.iterdir()) == []
