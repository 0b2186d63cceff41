"""``MTGModel``: the mapless trajectory generator (paper Sec. III, appendix "Architectural
Details"), one class for the four compared methods, built from ``models.parts``.

::

    ranges, intensity (B,S,R,W) ─ lidar encoder ─┐
                                                 ├─ condition MLP ─ c (B,C)
    velocities (B,V,2) ──────── velocity MLP ────┘        │
                                  eps ─ LatentMaps(c) ─ z_k (B,K,L), variance (B,K)
                                               [self-attention over the K latents]
                           TrajectoryDecoder(attended z_k, z_k, c) ─ trajectories (B,K,T,2)
                           [TraversabilityHead(c) ─ traversability (B,2,H',W')]

Inputs are a batch dict of tensors as made by ``mtgnav.data.dataset.collate`` (only "ranges",
"intensity" and "velocities" are read) or by ``observation_to_batch`` at inference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from mtgnav.config import ConfigError
from mtgnav.models.config import ModelConfig
from mtgnav.models.parts import (
    ENCODERS,
    LatentMaps,
    TrajectoryDecoder,
    TraversabilityHead,
    mlp,
)
from mtgnav.sensors.scan import Observation, ObservationError
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.localgrid import LocalGridConfig

_NOISE_SEED = 0  # seed of the fixed noise that deterministic generation uses ('sample')


@dataclass
class ModelOutput:
    """What ``MTGModel.forward`` returns.

    Attributes:
        trajectories: (B, K, T, 2) waypoints (x forward, y left) [m], robot frame, origin excluded.
        mu, logvar: (B, L) the Gaussian embedding of the observation.
        z_k: (B, K, L) the K latents fed to the decoder (before attention).
        variance: (B, K) mean variance of each latent, trace(A_k V A_k^T) / L.
        confidence: (B, K) 1 / (1 + variance) in (0, 1]; higher is more confident.
        traversability: (B, 2, H', W') the head's traversable logit and signed distance [m]
            per cell of ``MTGModel.head_grid``, or None for a model without a head.
    """

    trajectories: torch.Tensor
    mu: torch.Tensor
    logvar: torch.Tensor
    z_k: torch.Tensor
    variance: torch.Tensor
    confidence: torch.Tensor
    traversability: torch.Tensor | None = None


def head_grid(grid: LocalGridConfig, stride: int) -> LocalGridConfig:
    """The traversability head's grid: ``grid``'s extent in cells of ``stride`` x ``stride``
    of its cells; ConfigError when its shape is not a multiple of ``stride``."""
    h, w = grid.shape
    if h % stride or w % stride:
        raise ConfigError(
            f"the local grid's {h} x {w} cells are not a multiple of head_stride {stride}"
        )
    return LocalGridConfig(grid.x_range, grid.y_range, grid.resolution * stride)


def normalise_intensity(ranges: torch.Tensor, intensity: torch.Tensor) -> torch.Tensor:
    """Per-scan intensity normalisation: each scan's intensity over the mean of its returns,
    divided by 4 and clipped to [0, 1]; 0 where no return. (B, S, R, W) -> (B, S, R, W)."""
    hit = (ranges > 0).to(intensity.dtype)
    mean = (intensity * hit).sum((-2, -1), keepdim=True) / hit.sum((-2, -1), keepdim=True).clamp(
        min=1.0
    )
    return (intensity * hit / (4.0 * mean.clamp(min=1e-3))).clamp(0.0, 1.0)


class MTGModel(nn.Module):
    """K trajectories of T waypoints (``task``) from the last S lidar scans and V velocities
    (``sensor``); see the module docstring.

    ``forward(batch, sample=True)`` draws fresh noise (training). With ``sample=False`` the
    noise is fixed, so the output is a deterministic function of the input: 'dlow' uses the mean
    latent (eps = 0; the K maps alone spread the paths), 'sample' a fixed standard-normal draw
    per trajectory (stored in the state dict; eps = 0 would give K identical paths).
    """

    def __init__(
        self,
        cfg: ModelConfig,
        sensor: SensorSpec,
        task: TaskSpec,
        grid: LocalGridConfig | None = None,
    ) -> None:
        super().__init__()
        self.cfg, self.sensor, self.task = cfg, sensor, task
        self.lidar_shape = sensor.shape  # (R, W)
        self.lidar = ENCODERS[cfg.encoder](cfg, sensor)
        self.velocity = mlp([2 * sensor.n_velocities, *cfg.velocity_hidden, cfg.velocity_dim], True)
        self.condition = mlp(
            [cfg.lidar_dim + cfg.velocity_dim, *cfg.condition_hidden, cfg.cond_dim], True
        )
        self.latent = LatentMaps(cfg, task.k)
        self.attention = (
            nn.TransformerEncoderLayer(
                cfg.latent_dim,
                cfg.attention_heads,
                cfg.attention_ff,
                dropout=0.0,
                batch_first=True,
            )
            if cfg.attention
            else None
        )
        self.decoder = TrajectoryDecoder(cfg, task.n_waypoints)
        # The head's grid (None without a head): the training local grid (default: the
        # LocalGridConfig defaults) pooled by head_stride.
        self.head_grid = (
            head_grid(grid or LocalGridConfig(), cfg.head_stride)
            if cfg.traversability_head
            else None
        )
        self.head = (
            TraversabilityHead(cfg.cond_dim, self.head_grid.shape, cfg.head_channels)
            if self.head_grid is not None
            else None
        )
        gen = torch.Generator().manual_seed(_NOISE_SEED)
        noise = torch.randn(self.latent.noise_shape(1), generator=gen)
        self.register_buffer("fixed_noise", noise if cfg.latent == "sample" else noise * 0)

    def encode(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The condition c (B, cond_dim) of a batch."""
        ranges, intensity, vel = batch["ranges"], batch["intensity"], batch["velocities"]
        s, v = self.sensor.n_scans, self.sensor.n_velocities
        if ranges.shape[1:] != (s, *self.lidar_shape) or intensity.shape != ranges.shape:
            raise ValueError(
                f"ranges/intensity must be (B, {s}, {self.lidar_shape[0]}, "
                f"{self.lidar_shape[1]}), got {tuple(ranges.shape)}/{tuple(intensity.shape)}"
            )
        if vel.shape[1:] != (v, 2):
            raise ValueError(f"velocities must be (B, {v}, 2), got {tuple(vel.shape)}")
        if self.cfg.intensity_norm == "scan":
            intensity = normalise_intensity(ranges, intensity)
        lidar = self.lidar(ranges, intensity, vel)  # (B, lidar_dim)
        velocity = self.velocity(vel.flatten(1))  # (B, velocity_dim)
        return self.condition(torch.cat([lidar, velocity], 1))  # (B, cond_dim)

    def forward(
        self,
        batch: dict[str, torch.Tensor],
        sample: bool = True,
        noise: torch.Tensor | None = None,
    ) -> ModelOutput:
        """``noise``: an explicit standard-normal draw of ``latent.noise_shape(B)``, used instead
        of fresh (``sample``) or fixed noise (the ONNX export makes it a graph input)."""
        c = self.encode(batch)  # (B, C)
        shape = self.latent.noise_shape(c.shape[0])
        if noise is not None:
            eps = noise.expand(shape)
        else:
            eps = torch.randn(shape, device=c.device) if sample else self.fixed_noise.expand(shape)
        mu, logvar, z_k, variance = self.latent(c, eps)  # (B, L) x2, (B, K, L), (B, K)
        attended = z_k if self.attention is None else self.attention(z_k)  # (B, K, L)
        trajectories = self.decoder(attended, z_k, c)  # (B, K, T, 2)
        grid = None if self.head is None else self.head(c)  # (B, 2, H', W')
        return ModelOutput(trajectories, mu, logvar, z_k, variance, 1.0 / (1.0 + variance), grid)

    def generate(
        self, batch: dict[str, torch.Tensor], noise: torch.Tensor | None = None
    ) -> ModelOutput:
        """Deterministic inference: eval mode, no autograd, fixed noise (``sample=False``) or the
        given ``noise`` (``latent.noise_shape(B)``)."""
        training = self.training
        if training:
            self.eval()
        try:
            with torch.inference_mode():
                return self.forward(batch, sample=False, noise=noise)
        finally:
            if training:
                self.train()


def make_model(
    cfg: ModelConfig, sensor: SensorSpec, task: TaskSpec, grid: LocalGridConfig
) -> MTGModel:
    """Build the generator of ``task`` for ``sensor`` and check it against the training grid.

    The traversability loss samples the local grid's distance field at the waypoints, so the
    grid must contain the origin and the waypoints' reach ahead and to both sides (at most
    ``task.n_waypoints * step_clip`` per axis); behind the robot its border value is used.
    A traversability head predicts that grid pooled by ``cfg.head_stride``.
    """
    reach = task.n_waypoints * cfg.step_clip
    (x0, x1), (y0, y1) = grid.x_range, grid.y_range
    if not (x0 < 0 < x1 and x1 >= reach and y0 <= -reach and y1 >= reach):
        raise ConfigError(
            f"the local grid x {grid.x_range}, y {grid.y_range} must contain the origin and the "
            f"waypoints' reach of {reach:g} m ahead and sideways "
            f"({task.n_waypoints} steps x {cfg.step_clip} m)"
        )
    return MTGModel(cfg, sensor, task, grid)


def observation_to_batch(obs: Observation, sensor: SensorSpec) -> dict[str, torch.Tensor]:
    """An ``Observation`` validated against ``sensor`` (scan and velocity counts, beam
    directions) as a batch of one: ranges, intensity (in [0, 1]), velocities.

    Shapes: ranges, intensity (1, S, R, W) float32; velocities (1, V, 2) float32.
    """
    if not obs.geometry.same_as(sensor.geometry()):
        raise ObservationError(
            f"observation beams {obs.geometry.shape} are not the sensor's {sensor.shape} "
            "(rings, columns) with its elevations and azimuths"
        )
    obs.validate(sensor.n_scans, sensor.n_velocities)
    return {
        "ranges": torch.from_numpy(np.ascontiguousarray(obs.ranges, dtype=np.float32))[None],
        "intensity": torch.from_numpy(obs.intensity.astype(np.float32) / 255.0)[None],
        "velocities": torch.from_numpy(np.ascontiguousarray(obs.velocities, dtype=np.float32))[
            None
        ],
    }
