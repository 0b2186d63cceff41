"""Loading and saving traversability maps in the file formats robots already use.

Three formats:

- ROS ``map_server`` occupancy maps: a YAML (``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh``, optional ``mode``) beside a PGM/PNG. Occupancy is only
  free / occupied / unknown, so a round trip keeps one robot profile's traversability, not the
  classes.
- GND-style colour-legend PNGs (hand-labelled campus maps): alone, the user gives the
  resolution; with a YAML sidecar (``image``, ``resolution``, ``origin``, ``legend``; see
  ``load_colour_yaml``) they travel like a map_server map. Lossy for classes outside the legend.
- Our own lossless format: an 8-bit class-index PNG plus a YAML sidecar.

Image files store their top row first; maps store row 0 southmost (see ``world.grid``), so every
reader and writer flips rows. Every loader raises ``MapError`` naming the file and the problem;
every writer replaces its files atomically and writes the image before the YAML that points at it.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml
from PIL import Image

from mtgnav import safe_load
from mtgnav._io import atomic_path, atomic_write_text
from mtgnav.world.classes import CLASS_NAMES, NUM_CLASSES, Cls
from mtgnav.world.grid import MapError, SemanticMap

log = logging.getLogger(__name__)

__all__ = [
    "GND_LEGEND",
    "GND_TOLERANCE",
    "NATIVE_FORMAT",
    "NATIVE_VERSION",
    "load_colour_yaml",
    "load_gnd_map",
    "load_map",
    "load_ros_map",
    "load_semantic_map",
    "save_colour_yaml",
    "save_gnd_map",
    "save_ros_map",
    "save_semantic_map",
]

PathLike = str | os.PathLike

NATIVE_FORMAT = "mtgnav-semantic-map"
NATIVE_VERSION = 1

# map_saver's conventions: free 254, occupied 0, unknown 205, with thresholds that put 205 in
# the unknown band ((255 - 205) / 255 = 0.19608 is not < 0.196).
ROS_FREE, ROS_OCCUPIED, ROS_UNKNOWN = 254, 0, 205
ROS_OCCUPIED_THRESH, ROS_FREE_THRESH = 0.65, 0.196

GND_LEGEND: Mapping[tuple[int, int, int], Cls] = MappingProxyType(
    {
        (255, 0, 0): Cls.BUILDING,  # obstacles: buildings, trees
        (0, 255, 0): Cls.GRASS,  # off-road grass
        (0, 0, 255): Cls.ROAD,  # driveways, roads
        (255, 255, 0): Cls.CURB,  # stairs, curbs
        (255, 255, 255): Cls.SIDEWALK,  # fully traversable: sidewalks, concrete, ramps
        (0, 0, 0): Cls.UNKNOWN,
    }
)
# Largest RGB distance from a legend colour or from a blend of two, for GND pixels. Anti-aliased
# edges are blends: two-colour blends lie at distance 0 and blends of three default-legend colours
# within 82, while cyan / magenta-like colours (another legend) lie up to 180 away.
GND_TOLERANCE = 90.0
# A pixel within this RGB distance of a legend colour, or of a blend of two (an anti-aliased
# edge), is matched; if more than GND_WARN_SHARE of the pixels are not, loading warns (once per
# map and process).
GND_EXACT = 12.0
GND_WARN_SHARE = 0.05
# Anti-aliased edges are this many pixels wide at most (counted from an exact legend colour).
_EDGE_REACH = 2
GND_FORMAT = "mtgnav-colour-map"
# Classes the GND legend lacks are saved as a class that every robot profile treats the same way.
_GND_FOLD = {
    Cls.CROSSWALK: Cls.SIDEWALK,
    Cls.TREE: Cls.BUILDING,
    Cls.BUSH: Cls.BUILDING,
    Cls.WATER: Cls.BUILDING,
    Cls.OBSTACLE: Cls.BUILDING,
}
# PIL modes readable as 8-bit pixels, and what to convert them to ("P" depends on transparency).
_PIXEL_MODES = {
    "1": "L",
    "L": "L",
    "LA": "LA",
    "PA": "RGBA",
    "RGB": "RGB",
    "RGBA": "RGBA",
    "CMYK": "RGB",
    "YCbCr": "RGB",
}
_COLOUR_CHUNK = 4096  # unique colours classified per step, bounds memory to a few MB


# ----------------------------------------------------------------------------- shared helpers


def _read_yaml(path: Path) -> dict[str, Any]:
    """The YAML mapping in ``path``; MapError if missing, unparsable or not a mapping."""
    if not path.is_file():
        raise MapError(f"{path}: no such file")
    data = safe_load.load_yaml(path, MapError)
    if not isinstance(data, dict):
        raise MapError(f"{path}: expected a YAML mapping, got {type(data).__name__}")
    return data


def _require(data: dict[str, Any], keys: tuple[str, ...], path: Path) -> None:
    missing = [k for k in keys if k not in data]
    if missing:
        raise MapError(f"{path}: missing required key(s) {missing}")


def _number(value: Any, key: str, path: Path) -> float:
    """``value`` as a finite float; MapError for strings, bools, None, NaN and infinities."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapError(f"{path}: {key} must be a finite number, got {value!r}")
    return float(value)


def _resolution(value: Any, path: Path) -> float:
    res = _number(value, "resolution", path)
    if res <= 0:
        raise MapError(f"{path}: resolution must be positive, got {value!r}")
    return res


def _origin(value: Any, path: Path, allow_yaw: bool) -> tuple[float, float]:
    """(x, y) from ``[x, y]`` or, where ``allow_yaw``, ``[x, y, yaw]`` with yaw 0."""
    sizes = (2, 3) if allow_yaw else (2,)
    if not isinstance(value, list | tuple) or len(value) not in sizes:
        want = "[x, y] or [x, y, yaw]" if allow_yaw else "[x, y]"
        raise MapError(f"{path}: origin must be a list {want}, got {value!r}")
    xyz = [_number(v, "origin", path) for v in value]
    if len(xyz) == 3 and abs(xyz[2]) > 1e-9:
        raise MapError(
            f"{path}: origin yaw {xyz[2]:g} rad is not supported (rotated maps); "
            "re-export the map with yaw 0"
        )
    return xyz[0], xyz[1]


def _image_path(data: dict[str, Any], yaml_path: Path) -> Path:
    """The image a YAML refers to, relative to the YAML's folder; MapError if absent."""
    name = data["image"]
    if not isinstance(name, str) or not name:
        raise MapError(f"{yaml_path}: image must be a file name, got {name!r}")
    image = Path(name) if Path(name).is_absolute() else yaml_path.parent / name
    if not image.is_file():
        raise MapError(f"{yaml_path}: image file {image} does not exist")
    return image


def _read_pixels(path: Path, native: bool = False) -> np.ndarray:
    """Decoded pixels, top row first.

    Returns (H, W) uint8 for ``native`` (which must be an 8-bit grayscale PNG), else
    (H, W, C) uint8 with C in {1: L, 2: LA, 3: RGB, 4: RGBA}; alpha, if any, is the last channel.
    """
    if not path.is_file():
        raise MapError(f"{path}: no such image file")
    try:
        with Image.open(path) as im:
            im.load()
            fmt, mode = im.format, im.mode
            if mode == "P":
                target = "RGBA" if "transparency" in im.info else "RGB"
            else:
                target = _PIXEL_MODES.get(mode)
            if native:
                target = "L" if (fmt, mode) == ("PNG", "L") else None
            pixels = None if target is None else np.array(im.convert(target), dtype=np.uint8)
    except (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError) as e:
        raise MapError(f"{path}: cannot read image: {e}") from e
    if pixels is None and native:
        raise MapError(
            f"{path}: expected an 8-bit grayscale class-index PNG, got {fmt} mode {mode}"
        )
    if pixels is None:
        raise MapError(f"{path}: unsupported image mode {mode} (need 8-bit L/LA/RGB/RGBA)")
    return pixels if native else pixels.reshape(*pixels.shape[:2], -1)


def _write_image(path: Path, pixels: np.ndarray, fmt: str) -> None:
    """Atomically write (H, W) or (H, W, 3) uint8 pixels, top row first, as ``fmt``."""
    with atomic_path(path) as tmp:
        Image.fromarray(np.ascontiguousarray(pixels)).save(tmp, format=fmt)


def _write_yaml(path: Path, data: dict[str, Any]) -> None:
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)
    atomic_write_text(path, text)


def _sidecar_image(yaml_path: Path, suffix: str) -> Path:
    """Image path beside a YAML being written; insists on a YAML suffix so the two differ."""
    if yaml_path.suffix.lower() not in (".yaml", ".yml"):
        raise MapError(f"{yaml_path}: map metadata file must end in .yaml or .yml")
    return yaml_path.with_suffix(suffix)


def _make_map(
    rows_top_first: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    name: str,
    path: Path,
    require_profile: str | None,
) -> SemanticMap:
    """SemanticMap from (H, W) classes in image order; MapError naming ``path`` if unusable."""
    try:
        m = SemanticMap(np.flipud(rows_top_first).copy(), resolution, origin, name)
        if require_profile is not None:
            m.require_traversable(require_profile)
    except MapError as e:
        raise MapError(f"{path}: {e}") from e
    return m


# ----------------------------------------------------------------------------- ROS map_server


def load_ros_map(
    yaml_path: PathLike,
    *,
    occupied_class: Cls | int = Cls.BUILDING,
    free_class: Cls | int = Cls.SIDEWALK,
    require_profile: str | None = None,
) -> SemanticMap:
    """Load a ROS ``map_server`` map (YAML + PGM/PNG) as free / occupied / unknown classes.

    Follows map_server: a pixel's value v is the mean of its colour channels; its occupancy is
    p = (255 - v) / 255, or v / 255 with ``negate: 1``; p > occupied_thresh is occupied,
    p < free_thresh is free, anything else unknown. Fully transparent pixels are unknown.
    ``mode: scale`` is read like ``trinary`` (its in-between probabilities become unknown);
    ``mode: raw`` and rotated origins (yaw != 0) are rejected. Occupied cells get
    ``occupied_class``, free cells ``free_class``, unknown cells ``Cls.UNKNOWN``.
    """
    path = Path(yaml_path)
    occupied_class, free_class = Cls(occupied_class), Cls(free_class)
    data = _read_yaml(path)
    _require(
        data, ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"), path
    )
    resolution = _resolution(data["resolution"], path)
    origin = _origin(data["origin"], path, allow_yaw=True)
    negate = data["negate"]
    if isinstance(negate, bool):
        negate = int(negate)
    if not isinstance(negate, int) or negate not in (0, 1):
        raise MapError(f"{path}: negate must be 0 or 1, got {data['negate']!r}")
    occ_th = _number(data["occupied_thresh"], "occupied_thresh", path)
    free_th = _number(data["free_thresh"], "free_thresh", path)
    if not (0.0 <= free_th <= 1.0 and 0.0 <= occ_th <= 1.0):
        raise MapError(
            f"{path}: thresholds must lie in [0, 1], got free {free_th}, occupied {occ_th}"
        )
    if free_th >= occ_th:
        raise MapError(f"{path}: free_thresh {free_th} must be below occupied_thresh {occ_th}")
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale"):
        raise MapError(f"{path}: map mode {mode!r} is not supported (use trinary or scale)")

    pixels = _read_pixels(_image_path(data, path))
    has_alpha = pixels.shape[2] in (2, 4)
    value = pixels[..., : pixels.shape[2] - has_alpha].astype(np.float64).mean(axis=-1)
    p = value / 255.0 if negate else (255.0 - value) / 255.0
    classes = np.full(p.shape, int(Cls.UNKNOWN), dtype=np.uint8)
    classes[p > occ_th] = occupied_class
    classes[p < free_th] = free_class
    if has_alpha:
        classes[pixels[..., -1] == 0] = Cls.UNKNOWN
    return _make_map(classes, resolution, origin, path.stem, path, require_profile)


def save_ros_map(m: SemanticMap, yaml_path: PathLike, profile: str = "sidewalk") -> None:
    """Write ``m`` as a ROS ``map_server`` map: ``<stem>.pgm`` beside ``yaml_path``.

    Cells ``profile`` may cross are free (254), ``Cls.UNKNOWN`` cells unknown (205), all others
    occupied (0), with map_saver's thresholds; the origin is the map's lower-left corner, yaw 0.
    """
    path = Path(yaml_path)
    image = _sidecar_image(path, ".pgm")
    trav = m.traversable(profile)
    grey = np.where(trav, ROS_FREE, np.where(m.classes == Cls.UNKNOWN, ROS_UNKNOWN, ROS_OCCUPIED))
    _write_image(image, np.flipud(grey).astype(np.uint8), "PPM")
    meta = {
        "image": image.name,
        "mode": "trinary",
        "resolution": float(m.resolution),
        "origin": [float(m.origin[0]), float(m.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": ROS_OCCUPIED_THRESH,
        "free_thresh": ROS_FREE_THRESH,
    }
    _write_yaml(path, meta)


# ----------------------------------------------------------------------------- GND colour maps


def _legend_arrays(
    legend: Mapping[tuple[int, int, int], Cls | int] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Legend as ((K, 3) float64 colours, (K,) uint8 classes); ValueError if malformed."""
    legend = GND_LEGEND if legend is None else legend
    if not legend:
        raise ValueError("legend must name at least one colour")
    colours, classes = [], []
    for rgb, cls in legend.items():
        if len(rgb) != 3 or not all(isinstance(v, int) and 0 <= v <= 255 for v in rgb):
            raise ValueError(f"legend colour {rgb!r} must be three integers in [0, 255]")
        colours.append(rgb)
        classes.append(int(Cls(cls)))
    return np.array(colours, dtype=np.float64), np.array(classes, dtype=np.uint8)


def _classify_colours(
    rgb: np.ndarray, colours: np.ndarray, classes: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Class of each colour (U, 3) and its squared RGB distance to the legend: ((U,), (U,)).

    Anti-aliasing blends neighbouring legend colours, so each colour is matched to the nearest
    point on a segment between two legend colours (a single legend colour is the degenerate
    segment) and takes the class of that segment's nearer end. Plain nearest-colour matching
    would turn white/grass edge pixels into yellow (curb).
    """
    i, j = np.triu_indices(len(colours))  # (P,) pairs with i <= j
    start = colours[i]  # (P, 3)
    step = colours[j] - start  # (P, 3)
    norm2 = np.maximum((step * step).sum(-1), 1.0)  # (P,); degenerate segments give t = 0
    cls = np.empty(len(rgb), dtype=np.uint8)
    dist2 = np.empty(len(rgb), dtype=np.float64)
    for s in range(0, len(rgb), _COLOUR_CHUNK):
        rel = rgb[s : s + _COLOUR_CHUNK, None, :] - start  # (U, P, 3)
        t = np.clip((rel * step).sum(-1) / norm2, 0.0, 1.0)  # (U, P)
        d2 = ((rel - t[..., None] * step) ** 2).sum(-1)  # (U, P)
        best = d2.argmin(axis=1)
        rows = np.arange(len(best))
        near_end = np.where(t[rows, best] <= 0.5, i[best], j[best])
        cls[s : s + len(best)] = classes[near_end]
        dist2[s : s + len(best)] = d2[rows, best]
    return cls, dist2


def _unmatched_share(
    uniq_rgb: np.ndarray,
    uniq_d2: np.ndarray,
    inverse: np.ndarray,
    opaque: np.ndarray,
    colours: np.ndarray,
) -> float:
    """Share of the opaque pixels (H, W) that match no legend colour and are no anti-aliased
    edge: an edge pixel is a blend of two legend colours (squared distance ``uniq_d2`` (U,) to
    the nearest blend) within ``_EDGE_REACH`` pixels of a pixel of an exact legend colour. A
    region of blend colour (grey between black and white) is unmatched away from its rim."""
    from scipy.ndimage import binary_dilation

    to_legend = np.concatenate(  # (U,) squared distance to the nearest legend colour
        [
            ((uniq_rgb[i : i + _COLOUR_CHUNK, None] - colours[None]) ** 2).sum(-1).min(1)
            for i in range(0, len(uniq_rgb), _COLOUR_CHUNK)
        ]
    )
    exact = np.zeros(opaque.shape, dtype=bool)
    exact[opaque] = (to_legend <= GND_EXACT**2)[inverse]
    blend = np.zeros(opaque.shape, dtype=bool)
    blend[opaque] = (uniq_d2 <= GND_EXACT**2)[inverse]
    near_exact = binary_dilation(exact, np.ones((3, 3), bool), iterations=_EDGE_REACH)
    unmatched = opaque & ~exact & ~(blend & near_exact)
    return float(unmatched.sum()) / float(opaque.sum())


# Colour maps whose unmatched-colour warning this process gave (or was told a parent process
# gave): (resolved path, mtime [ns], size), so that a command warns once per map it loads.
_WARNED: set[tuple[str, int, int]] = set()


def _map_key(path: Path) -> tuple[str, int, int]:
    st = path.stat()
    return (str(path.resolve()), st.st_mtime_ns, st.st_size)


def _first_warning(path: Path) -> bool:
    """True the first time this process warns about colour map ``path`` (as it is now)."""
    key = _map_key(path)
    if key in _WARNED:
        return False
    _WARNED.add(key)
    return True


def colour_warning_given(path: PathLike) -> None:
    """Record that the colour-map warnings of ``path`` were given already (by the command
    that started this worker process), so that loading it again here stays quiet."""
    with contextlib.suppress(OSError):
        _WARNED.add(_map_key(Path(path)))


def load_gnd_map(
    png_path: PathLike,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
    *,
    legend: Mapping[tuple[int, int, int], Cls | int] | None = None,
    tolerance: float = GND_TOLERANCE,
    require_profile: str | None = None,
) -> SemanticMap:
    """Load a GND-style colour-legend map image; ``resolution`` [m/pixel] must be given.

    ``legend`` maps RGB colours to classes (default ``GND_LEGEND``). Fully transparent pixels
    (alpha 0) are unknown. Other pixels take the class of the nearest legend colour or blend of
    two (see ``_classify_colours``); pixels farther than ``tolerance`` (RGB distance) from every
    legend colour and blend raise MapError ("unknown colour") with their count and an example.
    ``origin`` is the map-frame position of the image's lower-left corner.
    """
    path = Path(png_path)
    res = _resolution(resolution, path)
    org = _origin(origin, path, allow_yaw=False)
    colours, legend_cls = _legend_arrays(legend)
    tolerance = _number(tolerance, "tolerance", path)
    pixels = _read_pixels(path)
    if pixels.shape[2] < 3:
        pixels = np.concatenate([np.repeat(pixels[..., :1], 3, axis=2), pixels[..., 1:]], axis=2)
    rgb = pixels[..., :3].astype(np.uint32)
    opaque = pixels[..., 3] > 0 if pixels.shape[2] == 4 else np.ones(rgb.shape[:2], dtype=bool)

    key = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]  # (H, W) packed colour
    uniq, inverse = np.unique(key[opaque], return_inverse=True)
    uniq_rgb = np.stack([uniq >> 16, (uniq >> 8) & 255, uniq & 255], axis=1).astype(np.float64)
    uniq_cls, uniq_d2 = _classify_colours(uniq_rgb, colours, legend_cls)
    far = uniq_d2 > tolerance**2
    if far.any():
        bad = np.zeros(key.shape, dtype=bool)
        bad[opaque] = far[inverse]
        row, col = np.argwhere(bad)[0]
        example = tuple(int(v) for v in rgb[row, col])
        names = ", ".join(
            f"{tuple(int(v) for v in c)} {Cls(int(k)).name.lower()}"
            for c, k in zip(colours, legend_cls, strict=True)
        )
        raise MapError(
            f"{path}: {int(bad.sum())} pixel(s) of unknown colour, farther than {tolerance:g} "
            f"from every legend colour and two-colour blend; e.g. RGB {example} at pixel "
            f"(x={col}, y={row}) from the top-left. Legend: {names}"
        )
    classes = np.full(key.shape, int(Cls.UNKNOWN), dtype=np.uint8)
    classes[opaque] = uniq_cls[inverse]
    share = _unmatched_share(uniq_rgb, uniq_d2, inverse, opaque, colours) if opaque.any() else 0.0
    if share > GND_WARN_SHARE and _first_warning(path):
        log.warning(
            "%s: %.0f%% of the pixels match no legend colour nor a blend of two (anti-aliased "
            "edges) and were classified as the nearest blend; is the legend right for this "
            "image? (legend colours: %s)",
            path,
            100 * share,
            ", ".join(str(tuple(int(v) for v in c)) for c in colours),
        )
    return _make_map(classes, res, org, path.stem, path, require_profile)


def save_gnd_map(
    m: SemanticMap,
    png_path: PathLike,
    *,
    legend: Mapping[tuple[int, int, int], Cls | int] | None = None,
) -> None:
    """Write ``m`` as an RGB colour-legend PNG (no metadata: keep the resolution yourself).

    Classes missing from the legend are folded into one that every robot profile treats alike
    (crosswalk -> sidewalk; tree, bush, water -> building); MapError if even that is missing.
    """
    path = Path(png_path)
    colours, legend_cls = _legend_arrays(legend)
    lut = np.zeros((NUM_CLASSES, 3), dtype=np.uint8)
    colour_of: dict[int, np.ndarray] = {}  # class -> its first legend colour
    for rgb, k in zip(colours, legend_cls, strict=True):
        colour_of.setdefault(int(k), rgb)
    missing = []
    for c in np.unique(m.classes):
        cls = Cls(int(c))
        target = cls if cls in colour_of else _GND_FOLD.get(cls)
        if target in colour_of:
            lut[cls] = colour_of[target]
        else:
            missing.append(cls.name.lower())
    if missing:
        raise MapError(f"{path}: the legend has no colour for class(es) {missing} of {m.name}")
    _write_image(path, np.flipud(lut[m.classes]), "PNG")


def _yaml_legend(value: Any, path: Path) -> dict[tuple[int, int, int], Cls]:
    """``legend:`` of a colour-map YAML (class name -> [r, g, b] or a list of them)."""
    if not isinstance(value, dict) or not value:
        raise MapError(f"{path}: legend must map class names to [r, g, b] colours, got {value!r}")
    legend: dict[tuple[int, int, int], Cls] = {}
    for cname, colours in value.items():
        if cname not in CLASS_NAMES:
            raise MapError(f"{path}: legend: unknown class {cname!r} (known: {list(CLASS_NAMES)})")
        if isinstance(colours, list) and colours and all(isinstance(c, list) for c in colours):
            items = colours
        else:
            items = [colours]
        for rgb in items:
            ok = isinstance(rgb, list) and len(rgb) == 3
            ok = ok and all(isinstance(v, int) and not isinstance(v, bool) for v in rgb)
            if not ok or not all(0 <= v <= 255 for v in rgb):
                raise MapError(
                    f"{path}: legend.{cname}: colour must be [r, g, b] in 0-255, got {rgb!r}"
                )
            legend[tuple(rgb)] = Cls(CLASS_NAMES.index(cname))
    return legend


def load_colour_yaml(yaml_path: PathLike, *, require_profile: str | None = None) -> SemanticMap:
    """Load a colour-legend PNG through its YAML sidecar, so that it travels like a
    map_server map::

        format: mtgnav-colour-map     # optional
        image: campus.png             # beside the YAML
        resolution: 0.1               # metres per pixel
        origin: [0.0, 0.0]            # map-frame position of the image's lower-left corner
        legend:                       # class name -> [r, g, b] (or a list of colours)
          sidewalk: [255, 255, 255]
          road: [0, 0, 255]
        tolerance: 90                 # optional, RGB distance (GND_TOLERANCE)
    """
    path = Path(yaml_path)
    data = _read_yaml(path)
    _require(data, ("image", "resolution", "origin", "legend"), path)
    tolerance = _number(data.get("tolerance", GND_TOLERANCE), "tolerance", path)
    m = load_gnd_map(
        _image_path(data, path),
        _resolution(data["resolution"], path),
        _origin(data["origin"], path, allow_yaw=True),
        legend=_yaml_legend(data["legend"], path),
        tolerance=tolerance,
        require_profile=require_profile,
    )
    name = data["name"] if isinstance(data.get("name"), str) else path.stem
    return SemanticMap(m.classes, m.resolution, m.origin, name)


def save_colour_yaml(
    m: SemanticMap,
    yaml_path: PathLike,
    *,
    legend: Mapping[tuple[int, int, int], Cls | int] | None = None,
) -> None:
    """Write ``m`` as a colour-legend PNG plus the YAML sidecar ``load_colour_yaml`` reads."""
    path = Path(yaml_path)
    image = _sidecar_image(path, ".png")
    save_gnd_map(m, image, legend=legend)
    table: dict[str, list] = {}
    for rgb, cls in (GND_LEGEND if legend is None else legend).items():
        table.setdefault(CLASS_NAMES[int(Cls(cls))], []).append([int(v) for v in rgb])
    meta = {
        "format": GND_FORMAT,
        "image": image.name,
        "resolution": float(m.resolution),
        "origin": [float(m.origin[0]), float(m.origin[1])],
        "legend": {k: v[0] if len(v) == 1 else v for k, v in table.items()},
        "name": m.name,
    }
    _write_yaml(path, meta)


# ----------------------------------------------------------------------------- native format


def save_semantic_map(m: SemanticMap, yaml_path: PathLike) -> None:
    """Write ``m`` losslessly: ``<stem>.png`` (8-bit class indices, north up) + YAML sidecar."""
    path = Path(yaml_path)
    image = _sidecar_image(path, ".png")
    _write_image(image, np.flipud(m.classes), "PNG")
    meta = {
        "format": NATIVE_FORMAT,
        "version": NATIVE_VERSION,
        "image": image.name,
        "shape": [int(m.shape[0]), int(m.shape[1])],
        "resolution": float(m.resolution),
        "origin": [float(m.origin[0]), float(m.origin[1])],
        "classes": {i: name for i, name in enumerate(CLASS_NAMES)},
        "name": m.name,
    }
    _write_yaml(path, meta)


def load_semantic_map(yaml_path: PathLike, *, require_profile: str | None = None) -> SemanticMap:
    """Load a map written by ``save_semantic_map``.

    Classes are matched by name through the file's ``classes`` table, so a file stays readable
    if class indices ever change. ``shape: [H, W]``, where present, must match the image.
    """
    path = Path(yaml_path)
    data = _read_yaml(path)
    _require(data, ("format", "version", "image", "resolution", "origin", "classes"), path)
    if data["format"] != NATIVE_FORMAT:
        raise MapError(f"{path}: format {data['format']!r} is not {NATIVE_FORMAT!r}")
    if data["version"] != NATIVE_VERSION or isinstance(data["version"], bool):
        raise MapError(f"{path}: unsupported version {data['version']!r} (need {NATIVE_VERSION})")
    resolution = _resolution(data["resolution"], path)
    origin = _origin(data["origin"], path, allow_yaw=False)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise MapError(f"{path}: name must be a string, got {name!r}")

    table = data["classes"]
    if not isinstance(table, dict) or not table:
        raise MapError(f"{path}: classes must be a mapping index -> class name, got {table!r}")
    lut = np.full(256, -1, dtype=np.int16)  # file value -> our class index, -1 if undeclared
    for idx, cname in table.items():
        if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx <= 255:
            raise MapError(f"{path}: class index {idx!r} must be an integer in [0, 255]")
        if cname not in CLASS_NAMES:
            raise MapError(f"{path}: unknown class name {cname!r} (known: {list(CLASS_NAMES)})")
        lut[idx] = CLASS_NAMES.index(cname)

    pixels = _read_pixels(_image_path(data, path), native=True)
    shape = data.get("shape")
    if shape is not None:
        if not (
            isinstance(shape, list)
            and len(shape) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in shape)
        ):
            raise MapError(f"{path}: shape must be [rows, cols], got {shape!r}")
        if tuple(shape) != pixels.shape:
            raise MapError(
                f"{path}: declared shape {tuple(shape)} does not match image shape {pixels.shape}"
            )
    mapped = lut[pixels]
    if (mapped < 0).any():
        bad = sorted(int(v) for v in np.unique(pixels[mapped < 0]))
        raise MapError(f"{path}: image holds class values {bad} missing from the classes table")
    return _make_map(mapped.astype(np.uint8), resolution, origin, name, path, require_profile)


# ----------------------------------------------------------------------------- dispatch


def load_map(path: PathLike, **kwargs: Any) -> SemanticMap:
    """Load a map of any supported format, told apart by content.

    A YAML with ``format: mtgnav-semantic-map`` is native; a YAML with ``image`` and
    ``resolution`` is ROS. A PNG whose ``<stem>.yaml``/``.yml`` sidecar names it loads through
    the sidecar; any other PNG is a GND colour map and needs ``resolution=``. ``kwargs`` go to
    the chosen loader (``require_profile`` works for all).
    """
    path = Path(path)
    if not path.is_file():
        raise MapError(f"{path}: no such file")
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise MapError(f"{path}: cannot read: {e}") from e
    if head == b"\x89PNG\r\n\x1a\n":
        for suffix in (".yaml", ".yml"):
            sidecar = path.with_suffix(suffix)
            if sidecar.is_file():
                meta = _read_yaml(sidecar)
                named = meta.get("image")
                if isinstance(named, str) and (sidecar.parent / named).resolve() == path.resolve():
                    return load_map(sidecar, **kwargs)
        if "resolution" not in kwargs:
            raise MapError(
                f"{path}: a colour-legend PNG without a YAML sidecar has no scale; "
                "pass resolution= (metres per pixel)"
            )
        return load_gnd_map(path, **kwargs)
    data = _read_yaml(path)
    given = kwargs.pop("resolution", None)
    if given is not None and "resolution" in data and data["resolution"] != given:
        raise MapError(
            f"{path}: the map file says resolution {data['resolution']!r} m/pixel; "
            f"--resolution {given:g} applies only to colour PNGs without a YAML (omit it)"
        )
    if data.get("format") == GND_FORMAT or ("legend" in data and "format" not in data):
        return load_colour_yaml(path, **kwargs)
    if "format" in data:
        if data["format"] != NATIVE_FORMAT:
            raise MapError(f"{path}: unknown map format {data['format']!r}")
        return load_semantic_map(path, **kwargs)
    if "image" in data and "resolution" in data:
        return load_ros_map(path, **kwargs)
    raise MapError(
        f"{path}: not a map file (expected a PNG, a ROS map YAML with image and resolution, "
        f"or a YAML with format: {NATIVE_FORMAT})"
    )
