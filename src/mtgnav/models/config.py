"""Typed configs of the trajectory generator and its loss, and the four compared methods.

``PRESETS`` maps each method of the paper's Table I to a (ModelConfig, LossConfig) pair. All four
share every layer size, the encoder and the decoder; they differ only in the method fields:
``ModelConfig.latent`` and ``ModelConfig.attention``, and the loss weights and modes.

| preset | latent | attention | reconstruction | diversity | traversability |
|--------|--------|-----------|----------------|-----------|----------------|
| cvae   | sample | off       | nearest        | none      | 0              |
| dlow   | dlow   | off       | nearest        | dlow      | 0              |
| mtg1   | dlow   | off       | nearest        | mtg       | 5              |
| mtg    | dlow   | on        | nearest        | mtg       | 5              |

All four have the traversability head (``traversability_head``, loss weight ``LossConfig.head``)
and per-scan intensity normalisation (``intensity_norm="scan"``); ModelConfig's own defaults
leave both off, as the checkpoints shipped before them were built.

All four reconstruct by the index-aligned waypoint distance (``nearest``) since the weights of
release 3: the paper's average-Hausdorff form (``coverage``) capped memorised coverage at 0.77
against 0.90 (docs/memorisation.md); it stays available as ``loss.reconstruction_mode``.

``released_sizes()`` is a ModelConfig with the layer sizes of the authors' released code, kept
for the side-by-side speed benchmark (``benchmarks/bench_model.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from mtgnav.config import ConfigError

ConvSpec = tuple[int, int, int, int]  # (out channels, square kernel, stride rows, stride columns)

METHOD_FIELDS = ("latent", "attention")  # the only ModelConfig fields in which PRESETS differ


def _positive_ints(cfg: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(cfg, name)
        values = value if isinstance(value, tuple) else (value,)
        if any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in values):
            raise ConfigError(f"{name} must be positive integer(s), got {value!r}")


# Bounds of the sizes a ModelConfig may ask for: a config is untrusted input (a checkpoint's
# JSON, a user's YAML) and is checked before any layer is allocated. The released sizes
# (``released_sizes``) use at most 2048-wide layers, 4 convolutions and 1824 columns.
MAX_WIDTH = 8192  # features of one layer (``*_dim``, ``*_hidden``, ``gru_hidden``, ...)
MAX_LAYERS = 16  # layers of one MLP or convolution stack
MAX_HEADS = 64  # attention heads
MAX_CHANNELS = 1024  # output channels of one convolution
MAX_KERNEL = 31  # convolution kernel side
MAX_STRIDE = 64  # convolution stride
MAX_COLUMNS = 36_000  # range_columns (a 0.01-degree lidar over 360 degrees)
MAX_POOL = 1024  # range_pool sides
MAX_VOXELS = 1_000_000  # max_voxels
MAX_GRID_CELLS = 4096  # BEV pillars along one axis of the region of interest
MAX_ROI = 1000.0  # [m] largest |bound| of the region of interest
MAX_STEP_CLIP = 100.0  # [m]

# The MLP hidden-width lists of a ModelConfig (each may be empty: no hidden layer).
HIDDEN_LISTS = (
    "lidar_hidden",
    "velocity_hidden",
    "condition_hidden",
    "map_hidden",
    "decoder_hidden",
    "h0_hidden",
    "output_hidden",
)


def _bounded(name: str, value: int, bound: int) -> None:
    if value > bound:
        raise ConfigError(f"ModelConfig.{name} {value:,} exceeds the bound {bound:,}")


def _sizes_within_bounds(cfg: ModelConfig) -> None:
    """ConfigError naming the field and its bound for any size beyond the module's bounds."""
    for name in ("lidar_dim", "velocity_dim", "cond_dim", "latent_dim", "attention_ff"):
        _bounded(name, getattr(cfg, name), MAX_WIDTH)
    _bounded("gru_hidden", cfg.gru_hidden, MAX_WIDTH)
    _bounded("head_channels", cfg.head_channels, MAX_CHANNELS)
    _bounded("head_stride", cfg.head_stride, MAX_STRIDE)
    for name in (*HIDDEN_LISTS, "point_channels"):
        widths = getattr(cfg, name)
        _bounded(f"{name} (layers)", len(widths), MAX_LAYERS)
        for w in widths:
            _bounded(name, w, MAX_WIDTH)
    _bounded("attention_heads", cfg.attention_heads, MAX_HEADS)
    for name in ("range_convs", "bev_convs"):
        convs = getattr(cfg, name)
        _bounded(f"{name} (layers)", len(convs), MAX_LAYERS)
        for channels, kernel, sr, sc in convs:
            _bounded(f"{name} channels", channels, MAX_CHANNELS)
            _bounded(f"{name} kernel", kernel, MAX_KERNEL)
            _bounded(f"{name} stride", max(sr, sc), MAX_STRIDE)
    if cfg.range_columns is not None:
        _bounded("range_columns", cfg.range_columns, MAX_COLUMNS)
    if cfg.range_pool is not None:
        _bounded("range_pool", max(cfg.range_pool), MAX_POOL)
    _bounded("max_voxels", cfg.max_voxels, MAX_VOXELS)
    _bounded("bev_ground_cells", cfg.bev_ground_cells, MAX_GRID_CELLS)
    for name in ("roi_x_range", "roi_y_range", "roi_z_range"):
        lo, hi = getattr(cfg, name)
        if not (-MAX_ROI <= lo and hi <= MAX_ROI):
            raise ConfigError(f"ModelConfig.{name} {(lo, hi)} exceeds the bound +-{MAX_ROI:g} m")
    for name in ("roi_x_range", "roi_y_range"):
        lo, hi = getattr(cfg, name)
        cells = (hi - lo) / cfg.bev_resolution
        if cells > MAX_GRID_CELLS:
            raise ConfigError(
                f"ModelConfig.bev_resolution {cfg.bev_resolution:g} m makes {cells:,.0f} pillars "
                f"along {name}, more than the bound {MAX_GRID_CELLS:,}"
            )
        if (hi - lo) / cfg.voxel_size > MAX_VOXELS:
            raise ConfigError(
                f"ModelConfig.voxel_size {cfg.voxel_size:g} m makes more than the bound "
                f"{MAX_VOXELS:,} voxels along {name}"
            )
    if cfg.step_clip > MAX_STEP_CLIP:
        raise ConfigError(
            f"ModelConfig.step_clip {cfg.step_clip:g} m exceeds the bound {MAX_STEP_CLIP:g} m"
        )


def _increasing(cfg: object, names: tuple[str, ...]) -> None:
    for name in names:
        lo, hi = getattr(cfg, name)
        if not hi > lo:
            raise ConfigError(f"{name} must be increasing, got {(lo, hi)}")


@dataclass
class ModelConfig:
    """Architecture of ``MTGModel``; layer widths named ``*_hidden`` exclude in- and outputs.

    Pipeline (see ``models.model``): lidar encoder -> ``lidar_dim``; velocity MLP ->
    ``velocity_dim``; condition MLP of both -> c (``cond_dim``); mu, logvar heads of c ->
    ``latent_dim``; K latents z_k (``latent``); optional self-attention over the K latents;
    GRU decoder per latent (shared weights) -> T steps, each ``tanh * step_clip`` (by default;
    ``step_head``, ``decoder_input``).

    What the model sees and generates is not here: K and T are the ``TaskSpec``'s; the scans,
    velocities, their periods, the max range and the mount height are the ``SensorSpec``'s
    (``make_model(cfg, sensor, task, grid)``).
    """

    # Method: the only fields in which the four PRESETS differ.
    latent: Literal["dlow", "sample"] = "dlow"  # dlow: K maps of one noise; sample: K CVAE draws
    attention: bool = True  # self-attention over the K latents (MTG); off is MTG^1

    # Output.
    step_clip: float = 1.0  # [m] largest |dx|, |dy| of one step (tanh scaling)
    # tanh: step = step_clip tanh(MLP(h_t)), bounded; linear: step = MLP(h_t), unbounded (then
    # step_clip only sizes the reach the training grid must cover). Ablated in
    # docs/memorisation.md.
    step_head: Literal["tanh", "linear"] = "tanh"
    # What the GRU reads at each step besides (d_k, z_k): constant: nothing, the same input at
    # every step; previous: the previous waypoint / 10 m (the origin first), fed back
    # autoregressively, so a step knows where the path already is.
    decoder_input: Literal["constant", "previous"] = "constant"

    # Traversability head: from the condition c, the robot-frame local traversability grid the
    # traversability loss samples, pooled to cells of ``head_stride`` x ``head_stride`` local
    # cells (0.8 m for the 0.2 m grid): a traversable logit and the signed distance [m] per
    # cell (``MTGModel.forward`` -> ``ModelOutput.traversability``). Off (no head, no output)
    # for the checkpoints shipped before it; on in every preset.
    traversability_head: bool = False
    head_stride: int = 4
    head_channels: int = 16
    # Intensity as the encoders see it: raw (uint8 / 255), or per scan divided by the mean over
    # the scan's returns and scaled by 1/4 (clipped to [0, 1]): a lidar's global reflectivity
    # scale then cancels out.
    intensity_norm: Literal["none", "scan"] = "none"

    # Observation.
    # 'range' is the default for speed: batch-1 generate at 1 CPU thread took about 3.3 ms with
    # it, 4.6 ms with 'bev' and 10 ms with 'points' (benchmarks/bench_model.py).
    encoder: Literal["range", "points", "bev"] = "range"
    front_sector_deg: float = 200.0  # [deg] azimuth sector centred ahead that encoders see

    # 'range' encoder: valid 2D convs over (scans [x 2 with intensity], rings, columns).
    range_intensity: bool = True  # add the intensity images as channels (3 -> 6)
    range_columns: int | None = None  # resample the sector to this many columns; None: native
    range_convs: tuple[ConvSpec, ...] = ((16, 3, 1, 4), (32, 3, 1, 2), (32, 3, 2, 2), (64, 3, 2, 2))
    range_pool: tuple[int, int] | None = (1, 16)  # adaptive max pool before flattening

    # 'points' and 'bev' encoders: region of interest in the robot frame (z above the ground).
    roi_x_range: tuple[float, float] = (-8.0, 24.0)  # [m]
    roi_y_range: tuple[float, float] = (-16.0, 16.0)  # [m]
    roi_z_range: tuple[float, float] = (-2.0, 4.0)  # [m]
    voxel_size: float = 0.08  # [m] 'points': one point per voxel and scan (mean)
    max_voxels: int = 2048  # 'points': voxels per frame fed to the pointwise MLP
    point_channels: tuple[int, ...] = (32, 64, 128)  # 'points': shared pointwise MLP widths
    bev_resolution: float = 0.5  # [m] 'bev': pillar size
    bev_ground_cells: int = 4  # 'bev': local ground = lowest point of blocks of this many cells
    bev_convs: tuple[ConvSpec, ...] = ((16, 3, 2, 2), (32, 3, 2, 2), (64, 3, 2, 2))

    # Sizes shared by all encoders and methods.
    lidar_hidden: tuple[int, ...] = ()
    lidar_dim: int = 128
    velocity_hidden: tuple[int, ...] = (32,)
    velocity_dim: int = 32
    condition_hidden: tuple[int, ...] = (256,)
    cond_dim: int = 128
    latent_dim: int = 64
    map_hidden: tuple[int, ...] = (128,)  # trunk of the A_k(c), b_k(c) heads ('dlow')
    attention_heads: int = 4
    attention_ff: int = 128
    decoder_hidden: tuple[int, ...] = (128,)  # MLP of (attended z_k, c): the decoder condition
    h0_hidden: tuple[int, ...] = ()  # MLP of z_k -> initial GRU state
    gru_hidden: int = 128
    output_hidden: tuple[int, ...] = (64,)  # MLP of the GRU state -> (dx, dy)

    def __post_init__(self) -> None:
        _positive_ints(
            self,
            (
                "point_channels",
                "max_voxels",
                "bev_ground_cells",
                "lidar_dim",
                "velocity_dim",
                "cond_dim",
                "latent_dim",
                "attention_heads",
                "attention_ff",
                "gru_hidden",
                "head_stride",
                "head_channels",
            ),
        )
        if self.intensity_norm not in ("none", "scan"):
            raise ConfigError(
                f"intensity_norm must be 'none' or 'scan', got {self.intensity_norm!r}"
            )
        for name in HIDDEN_LISTS:
            if getattr(self, name):
                _positive_ints(self, (name,))
        for name in ("range_convs", "bev_convs"):
            convs = getattr(self, name)
            if not convs:
                raise ConfigError(f"{name} must list at least one convolution")
            for spec in convs:
                if len(spec) != 4 or any(isinstance(v, bool) or v < 1 for v in spec):
                    raise ConfigError(f"{name}: {spec!r} is not (channels, kernel, sr, sc) >= 1")
        if not self.step_clip > 0:
            raise ConfigError(f"step_clip must be positive, got {self.step_clip}")
        for name in ("voxel_size", "bev_resolution"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive [m], got {getattr(self, name)}")
        if not 0 < self.front_sector_deg <= 360:
            raise ConfigError(f"front_sector_deg must lie in (0, 360], got {self.front_sector_deg}")
        if self.range_columns is not None and self.range_columns < 1:
            raise ConfigError(f"range_columns must be >= 1 or null, got {self.range_columns}")
        if self.range_pool is not None and min(self.range_pool) < 1:
            raise ConfigError(f"range_pool must be positive or null, got {self.range_pool}")
        _increasing(self, ("roi_x_range", "roi_y_range", "roi_z_range"))
        _sizes_within_bounds(self)
        if self.latent_dim % self.attention_heads:
            raise ConfigError(
                f"latent_dim ({self.latent_dim}) must be a multiple of attention_heads "
                f"({self.attention_heads})"
            )


@dataclass
class LossConfig:
    """Weights and modes of the loss terms (``models.losses``).

    Paper: L = b1 KL + b2 (d_h(tau_c, tau_k) + L_D) + b3 L_c; here b1 = ``kl``, b2 =
    ``reconstruction`` = ``diversity``, b3 = ``traversability``, plus the final-point term of the
    reconstruction (Sec. III-C). A term is computed only when its weight is > 0.
    """

    # Weights.
    kl: float = 0.01
    reconstruction: float = 1.0
    final: float = 1.0
    diversity: float = 1.0
    # 5 from benchmarks/sweep_traversability.sh (mtg, 1,000 steps each, default dataset; val
    # coverage / share of waypoints on non-traversable ground): w=1 0.408/0.338, w=3 0.404/0.175,
    # w=5 0.410/0.159, w=10 0.367/0.095. 5 halves the non-traversable share at no coverage cost;
    # 10 cuts it further but costs 0.04 coverage.
    traversability: float = 5.0
    # The traversability head's term (``models.losses.head_loss``): binary cross-entropy of its
    # traversable logits plus the L1 error of its signed distance (clipped to +-head_sdf_clip)
    # [m], per head cell. Computed only for a model with a head.
    head: float = 1.0
    head_sdf_clip: float = 3.0  # [m]

    # Method.
    # coverage: each ground-truth path to its nearest generated path by average Hausdorff
    #   distance (the paper's L_CVAE); nearest: classic min-of-K, the same assignment by the
    #   index-aligned mean waypoint distance (ADE), which is also the distance penalised.
    reconstruction_mode: Literal["coverage", "nearest"] = "nearest"
    diversity_mode: Literal["mtg", "dlow", "none"] = "mtg"
    # Which generated path each ground truth trains (reconstruction, final point, and MTG's
    # effective paths): nearest: its nearest (the paper), two ground truths may share one;
    # unique: a one-to-one matching of least total distance (Hungarian).
    assignment: Literal["nearest", "unique"] = "nearest"

    # Term settings.
    dlow_sigma: float = 100.0  # [m^2] DLow's scale of the squared distance of flattened paths
    traversability_margin: float = 0.5  # [m] robot radius (~0.3) + 0.2 clearance
    traversability_samples: int = 4  # points per path segment, the origin's segment included

    def __post_init__(self) -> None:
        for name in ("kl", "reconstruction", "final", "diversity", "traversability", "head"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"loss weight {name} must be >= 0, got {getattr(self, name)}")
        if not self.dlow_sigma > 0:
            raise ConfigError(f"dlow_sigma must be positive, got {self.dlow_sigma}")
        if not self.traversability_margin >= 0:
            raise ConfigError(
                f"traversability_margin must be >= 0, got {self.traversability_margin}"
            )
        if not self.head_sdf_clip > 0:
            raise ConfigError(f"head_sdf_clip must be positive [m], got {self.head_sdf_clip}")
        _positive_ints(self, ("traversability_samples",))


def tiny_sizes() -> dict[str, object]:
    """ModelConfig fields of a model small enough to train in seconds (tests, smoke runs).

    Given as overrides so they combine with any preset: ``config_for_variant(v, model=...)``.
    """
    return {
        "range_columns": 24,
        "range_convs": [[4, 3, 1, 2], [8, 3, 2, 2]],
        "range_pool": [1, 2],
        "lidar_dim": 8,
        "velocity_hidden": [8],
        "velocity_dim": 8,
        "condition_hidden": [16],
        "cond_dim": 16,
        "latent_dim": 8,
        "map_hidden": [16],
        "attention_heads": 2,
        "attention_ff": 16,
        "decoder_hidden": [16],
        "gru_hidden": 16,
        "output_hidden": [8],
        "head_channels": 4,
    }


def released_sizes() -> ModelConfig:
    """The layer sizes of the authors' released code (range-image mode, K = 5, attention on).

    Range-only input (3 scans) resampled to 1824 columns over 200 degrees; convs 3->8->16->32->32
    (output 32 x 2 x 112 = 7168); FC 7168->2048->1024->512; velocity 20->64->128->256;
    condition 768->1024->2048->512->512; latent 512; A, b trunk 512->256->256; attention d 512,
    4 heads, ff 1024; decoder condition (512+512)->512->512; h0 512->512->512; GRU hidden 512
    (input 1024); output 512->256->64->2. Activations are ours (LeakyReLU 0.2).
    """
    return ModelConfig(
        encoder="range",
        range_intensity=False,
        range_columns=1824,
        range_convs=((8, 5, 1, 2), (16, 5, 1, 2), (32, 3, 1, 2), (32, 3, 2, 2)),
        range_pool=None,
        lidar_hidden=(2048, 1024),
        lidar_dim=512,
        velocity_hidden=(64, 128),
        velocity_dim=256,
        condition_hidden=(1024, 2048, 512),
        cond_dim=512,
        latent_dim=512,
        map_hidden=(256, 256),
        attention_heads=4,
        attention_ff=1024,
        decoder_hidden=(512, 512),
        h0_hidden=(512,),
        gru_hidden=512,
        output_hidden=(256, 64),
    )


# Shared by the four presets (not method fields): every variant gets the same head and input.
_SHARED = {"traversability_head": True, "intensity_norm": "scan"}

PRESETS: dict[str, tuple[ModelConfig, LossConfig]] = {
    "cvae": (
        ModelConfig(latent="sample", attention=False, **_SHARED),
        LossConfig(diversity_mode="none", diversity=0.0, traversability=0.0),
    ),
    "dlow": (
        ModelConfig(latent="dlow", attention=False, **_SHARED),
        LossConfig(diversity_mode="dlow", traversability=0.0),
    ),
    "mtg1": (
        ModelConfig(latent="dlow", attention=False, **_SHARED),
        LossConfig(diversity_mode="mtg"),
    ),
    "mtg": (
        ModelConfig(latent="dlow", attention=True, **_SHARED),
        LossConfig(diversity_mode="mtg"),
    ),
}
