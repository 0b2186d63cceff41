"""Train-time augmentation of batches: sensors as they are, not as simulated.

Robots differ from each other and from the simulator in ways the dataset does not vary: how
bright their lidar's intensity is (or whether it has any), the rings their own body hides, the
mast or bumper that returns within a metre, the columns a spinning lidar drops or doubles, the
bias and noise of their odometry. ``augment_batch`` draws each of these per sample with its own
probability, on torch tensors, vectorised over the batch. A sample's body and mount artefacts
(hidden rings, spurious near returns, intensity scale or absence, odometry bias) are the same on
all its S scans (they come from one robot); column dropouts are drawn per scan.

Batch keys read and replaced: ``ranges`` (B, S, R, W) float32 [m], 0 = no return (ring 0 is the
lowest); ``intensity`` (B, S, R, W) in [0, 1], 0 where no return; ``velocities`` (B, V, 2)
(v [m/s], w [rad/s]). Every other key passes through. The random numbers come from the given
``torch.Generator`` (on the CPU), so a batch's augmentation is a function of its seed alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from mtgnav.config import ConfigError
from mtgnav.sensors.pointcloud import CloudConfig

# The intensity the planner gives a cloud without one, normalised as the dataset normalises
# intensity (uint8 / 255).
MISSING_INTENSITY = CloudConfig().missing_intensity / 255.0

_PROBABILITIES = (
    "intensity_scale",
    "intensity_absent",
    "low_rings",
    "spurious",
    "columns",
    "odometry",
)


@dataclass
class AugmentConfig:
    """Which augmentations a training batch gets; each ``p_*`` is a probability per sample
    (``p_columns``: per scan). ``enabled`` False (or every probability 0) is the identity."""

    enabled: bool = True
    # Intensity scaled by U(lo, hi), clipped to [0, 1] (another lidar's reflectivity scale), and
    # intensity absent (every return gets MISSING_INTENSITY, as the planner gives such clouds).
    # On since the presets normalise intensity per scan (ModelConfig.intensity_norm): a global
    # scale then cancels out but for the clipping, and the model learns to plan without
    # intensity at all. (Without that normalisation, p 0.5 / 0.1 cost MTG 0.07 validation
    # coverage after 1,500 steps: docs/data.md, "Sensors as they are".)
    p_intensity_scale: float = 0.5
    intensity_scale: tuple[float, float] = (0.5, 1.5)
    p_intensity_absent: float = 0.1
    # The lowest 1..low_rings_max rings blanked over an azimuth sector (the robot's body).
    p_low_rings: float = 0.3
    low_rings_max: int = 3
    low_rings_sector_deg: tuple[float, float] = (60.0, 360.0)
    # Spurious near returns (mast, bumper): a sector of a few columns, some rings, U(lo, hi) m.
    p_spurious: float = 0.2
    spurious_range: tuple[float, float] = (0.3, 1.0)
    spurious_columns: tuple[int, int] = (2, 6)  # sector width [columns], inclusive
    spurious_ring_share: float = 0.5  # probability of each ring being hit inside the sector
    # Doubled and empty azimuth columns, per scan: a share of columns copies its neighbour
    # (half of it) or is zeroed (the other half).
    p_columns: float = 0.3
    column_share: float = 0.03
    # Odometry: per-sample bias plus per-reading noise, std of (v [m/s], w [rad/s]).
    p_odometry: float = 0.5
    odometry_bias: tuple[float, float] = (0.05, 0.03)
    odometry_noise: tuple[float, float] = (0.03, 0.02)

    def __post_init__(self) -> None:
        for name in _PROBABILITIES:
            p = getattr(self, f"p_{name}")
            if not 0.0 <= p <= 1.0:
                raise ConfigError(f"AugmentConfig.p_{name} must lie in [0, 1], got {p}")
        for name, low in (
            ("intensity_scale", 0.0),
            ("low_rings_sector_deg", 0.0),
            ("spurious_range", 0.0),
            ("spurious_columns", 1),
        ):
            lo, hi = getattr(self, name)
            if not low <= lo <= hi:
                raise ConfigError(
                    f"AugmentConfig.{name} must be (lo, hi) with {low} <= lo <= hi, got {(lo, hi)}"
                )
        if self.low_rings_sector_deg[1] > 360.0:
            raise ConfigError(
                "AugmentConfig.low_rings_sector_deg must be <= 360, got "
                f"{self.low_rings_sector_deg}"
            )
        if self.low_rings_max < 1:
            raise ConfigError(f"AugmentConfig.low_rings_max must be >= 1, got {self.low_rings_max}")
        for name in ("spurious_ring_share", "column_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(
                    f"AugmentConfig.{name} must lie in [0, 1], got {getattr(self, name)}"
                )
        for name in ("odometry_bias", "odometry_noise"):
            if min(getattr(self, name)) < 0:
                raise ConfigError(f"AugmentConfig.{name} must be >= 0, got {getattr(self, name)}")

    @property
    def active(self) -> bool:
        """Whether any augmentation can change a batch."""
        return self.enabled and any(getattr(self, f"p_{n}") > 0 for n in _PROBABILITIES)


def augment_seed(seed: int, rank: int, step: int) -> int:
    """Seed of the augmentation of training step ``step`` on ``rank`` of a run seeded ``seed``:
    a function of the three alone, so a resumed run augments its batches as the unbroken one."""
    seq = np.random.SeedSequence([int(seed), int(rank), int(step), 0xA06])
    return int(seq.generate_state(1)[0])


def augment_batch(
    batch: dict[str, Any],
    cfg: AugmentConfig,
    generator: torch.Generator,
    deg_per_column: float | None = None,
) -> dict[str, Any]:
    """A copy of ``batch`` with ``ranges``, ``intensity`` and ``velocities`` augmented.

    ``deg_per_column`` is the lidar's azimuth resolution (default 360 / W); the input tensors
    are not modified. Random numbers are drawn on the CPU from ``generator`` and moved to the
    batch's device, the same numbers whichever the device.
    """
    if not cfg.active:
        return dict(batch)
    ranges, intensity, vel = batch["ranges"], batch["intensity"], batch["velocities"]
    b, s, r, w = ranges.shape
    dev = ranges.device
    deg = 360.0 / w if deg_per_column is None else float(deg_per_column)

    def rand(*shape: int) -> torch.Tensor:
        return torch.rand(shape, generator=generator).to(dev)

    def on(p: float, *shape: int) -> torch.Tensor:
        return rand(*(shape or (b,))) < p

    ranges, intensity = ranges.clone(), intensity.clone()
    cols = torch.arange(w, device=dev)
    rings = torch.arange(r, device=dev)

    # Body: the lowest rings blanked over an azimuth sector, on every scan of the sample.
    hit = on(cfg.p_low_rings)
    n_rings = 1 + (rand(b) * cfg.low_rings_max).long().clamp(max=cfg.low_rings_max - 1)
    lo, hi = cfg.low_rings_sector_deg
    width = lo + (hi - lo) * rand(b)
    centre = 360.0 * rand(b)
    diff = torch.remainder(cols[None, :] * deg - centre[:, None] + 180.0, 360.0) - 180.0
    sector = diff.abs() <= width[:, None] / 2  # (B, W)
    low = rings[None, :] < n_rings[:, None]  # (B, R)
    blank = (hit[:, None, None] & low[:, :, None] & sector[:, None, :])[:, None]  # (B, 1, R, W)
    ranges = ranges.masked_fill(blank, 0.0)
    intensity = intensity.masked_fill(blank, 0.0)

    # Mast / body returns within a metre: a few columns, some rings, the same on every scan.
    hit = on(cfg.p_spurious)
    c_lo, c_hi = cfg.spurious_columns
    n_cols = c_lo + (rand(b) * (c_hi - c_lo + 1)).long().clamp(max=c_hi - c_lo)
    start = (rand(b) * w).long().clamp(max=w - 1)
    in_cols = torch.remainder(cols[None, :] - start[:, None], w) < n_cols[:, None]  # (B, W)
    in_rings = rand(b, r) < cfg.spurious_ring_share  # (B, R)
    near = (hit[:, None, None] & in_rings[:, :, None] & in_cols[:, None, :])[:, None]
    r_lo, r_hi = cfg.spurious_range
    near_range = (r_lo + (r_hi - r_lo) * rand(b, 1, r, w)).to(ranges.dtype)
    near_int = (0.1 + 0.5 * rand(b, 1, r, w)).to(intensity.dtype)
    ranges = torch.where(near, near_range, ranges)
    intensity = torch.where(near, near_int, intensity)

    # Doubled and empty columns, drawn per scan.
    hit = on(cfg.p_columns, b, s)
    u = rand(b, s, w)
    half = cfg.column_share / 2
    empty = (hit[..., None] & (u < half))[:, :, None, :]  # (B, S, 1, W)
    double = (hit[..., None] & (u >= half) & (u < cfg.column_share))[:, :, None, :]
    ranges_prev = torch.roll(ranges, 1, dims=-1)
    intensity_prev = torch.roll(intensity, 1, dims=-1)
    ranges = torch.where(double, ranges_prev, ranges).masked_fill(empty, 0.0)
    intensity = torch.where(double, intensity_prev, intensity).masked_fill(empty, 0.0)

    # Intensity: another scale, or none at all (every return the planner's constant).
    hit = on(cfg.p_intensity_scale)
    s_lo, s_hi = cfg.intensity_scale
    scale = (s_lo + (s_hi - s_lo) * rand(b)).to(intensity.dtype)
    scaled = (intensity * scale[:, None, None, None]).clamp(0.0, 1.0)
    intensity = torch.where(hit[:, None, None, None], scaled, intensity)
    hit = on(cfg.p_intensity_absent)
    missing = torch.where(
        ranges > 0, torch.full_like(intensity, MISSING_INTENSITY), torch.zeros_like(intensity)
    )
    intensity = torch.where(hit[:, None, None, None], missing, intensity)

    # Odometry: a bias per sample plus noise per reading.
    hit = on(cfg.p_odometry)
    v = vel.shape[1]
    bias = torch.randn((b, 1, 2), generator=generator) * torch.tensor(cfg.odometry_bias)
    noise = torch.randn((b, v, 2), generator=generator) * torch.tensor(cfg.odometry_noise)
    delta = ((bias + noise) * hit[:, None, None].cpu()).to(device=vel.device, dtype=vel.dtype)
    out = dict(batch)
    out["ranges"], out["intensity"], out["velocities"] = ranges, intensity, vel + delta
    return out
