"""Colour-legend PNGs travel with a YAML sidecar like map_server maps, and a picture that is not
in the legend's colours is flagged with the share of pixels that match none."""

import logging

import numpy as np
import pytest
from PIL import Image

from mtgnav.world import Cls, SemanticMap
from mtgnav.world.grid import MapError
from mtgnav.world.io import (
    GND_EXACT,
    GND_WARN_SHARE,
    load_map,
    save_colour_yaml,
    save_semantic_map,
)


def _campus():
    classes = np.full((40, 60), int(Cls.SIDEWALK), np.uint8)
    classes[:10] = Cls.ROAD
    classes[20:, 30:] = Cls.GRASS
    classes[30:, :10] = Cls.BUILDING
    return SemanticMap(classes, 0.25, (5.0, -3.0), "campus")


def test_a_colour_png_with_its_yaml_sidecar_loads_with_scale_origin_and_legend(tmp_path):
    m = _campus()
    save_colour_yaml(m, tmp_path / "campus.yaml")
    for path in (tmp_path / "campus.yaml", tmp_path / "campus.png"):
        back = load_map(path)
        assert np.array_equal(back.classes, m.classes)
        assert back.resolution == 0.25 and back.origin == (5.0, -3.0)


def test_a_sidecar_legend_of_its_own_colours_is_used(tmp_path):
    pixels = np.zeros((4, 4, 3), np.uint8)
    pixels[:2] = (10, 200, 10)  # top rows: lawn in this legend
    pixels[2:] = (250, 250, 250)
    Image.fromarray(pixels).save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(
        "image: m.png\nresolution: 0.5\norigin: [0, 0]\n"
        "legend:\n  grass: [10, 200, 10]\n  sidewalk: [250, 250, 250]\n"
    )
    m = load_map(tmp_path / "m.yaml")
    assert (m.classes[2:] == Cls.GRASS).all() and (m.classes[:2] == Cls.SIDEWALK).all()
    (tmp_path / "m.yaml").write_text("image: m.png\nresolution: 0.5\norigin: [0, 0]\nlegend: {}\n")
    with pytest.raises(MapError, match="m.yaml: legend"):
        load_map(tmp_path / "m.yaml")


def test_a_picture_off_the_legend_warns_with_its_share(tmp_path, caplog):
    pixels = np.full((10, 10, 3), 255, np.uint8)
    pixels[:6] = (128, 128, 128)  # a grey between black and white: 60% off the legend
    Image.fromarray(pixels).save(tmp_path / "photo.png")
    with caplog.at_level(logging.WARNING, logger="mtgnav"):
        load_map(tmp_path / "photo.png", resolution=0.1)
    # the two grey rows beside the white could be an anti-aliased edge; the other four cannot
    assert "40% of the pixels match no legend colour" in caplog.text
    caplog.clear()
    pixels[:6] = (255, 255, 255)
    Image.fromarray(pixels).save(tmp_path / "clean.png")
    with caplog.at_level(logging.WARNING, logger="mtgnav"):
        load_map(tmp_path / "clean.png", resolution=0.1)
    assert caplog.text == ""


def test_resolution_given_for_a_yaml_map_must_agree_with_it(tmp_path):
    path = tmp_path / "m.yaml"
    save_semantic_map(_campus(), path)
    assert load_map(path, resolution=0.25).resolution == 0.25
    with pytest.raises(MapError, match="says resolution 0.25"):
        load_map(path, resolution=0.1)


def _anti_aliased(path, seed=0):
    """A 120 x 120 colour map of legend-coloured blobs drawn at 4x and box-filtered down, as a
    drawing program anti-aliases: every edge pixel is a blend of its two neighbours' colours."""
    rng = np.random.default_rng(seed)
    big = np.full((480, 480, 3), 255, np.uint8)
    yy, xx = np.mgrid[:480, :480]
    for colour in [(0, 255, 0), (255, 0, 0), (0, 0, 255), (255, 255, 0)] * 12:
        cx, cy, r = rng.uniform(0, 480), rng.uniform(0, 480), rng.uniform(10, 40)
        big[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = colour
    small = Image.fromarray(big).resize((120, 120), Image.Resampling.BOX)
    small.save(path)
    return np.asarray(small)


def test_anti_aliased_edges_are_not_counted_as_unmatched(tmp_path, caplog):
    pixels = _anti_aliased(tmp_path / "drawn.png")
    legend = np.array([(0, 255, 0), (255, 0, 0), (0, 0, 255), (255, 255, 0), (255, 255, 255)])
    d2 = ((pixels[:, :, None].astype(int) - legend) ** 2).sum(-1)  # (H, W, 5)
    assert (d2 > GND_EXACT**2).all(-1).mean() > GND_WARN_SHARE  # more blends than the share
    with caplog.at_level(logging.WARNING, logger="mtgnav"):
        load_map(tmp_path / "drawn.png", resolution=0.1)
    assert caplog.text == ""


def test_the_unmatched_colour_warning_is_given_once_per_map(tmp_path, caplog):
    from mtgnav.world.io import colour_warning_given

    pixels = np.full((10, 10, 3), (128, 0, 128), np.uint8)  # purple: no legend colour
    Image.fromarray(pixels).save(tmp_path / "a.png")
    Image.fromarray(pixels).save(tmp_path / "b.png")
    with caplog.at_level(logging.WARNING, logger="mtgnav"):
        for _ in range(3):  # as data build loads it (the command, then each area)
            load_map(tmp_path / "a.png", resolution=0.1, tolerance=255)
    assert caplog.text.count("match no legend colour") == 1
    caplog.clear()
    colour_warning_given(tmp_path / "b.png")  # a worker process: its command warned already
    with caplog.at_level(logging.WARNING, logger="mtgnav"):
        load_map(tmp_path / "b.png", resolution=0.1, tolerance=255)
    assert caplog.text == ""
