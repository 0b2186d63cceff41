"""The parts ``MTGModel`` is built from: lidar encoders, latent maps, attention, decoder.

Shapes: B batch, S scans (oldest first), R rings, W columns (W' after the front-sector crop),
V velocity readings, K trajectories, L latent size, T waypoints, C channels.

The three lidar encoders are interchangeable (``ModelConfig.encoder``); each maps
``(ranges, intensity, velocities)`` to a (B, lidar_dim) feature:

- ``RangeEncoder``: 2D convs over the range (and intensity) images of the front sector;
- ``PointEncoder``: 0.08 m voxel down-sampling of the motion-compensated points of the S scans,
  a shared pointwise MLP and a max pool per frame (PointNet style);
- ``BevEncoder``: pillars of the motion-compensated points (per scan: occupancy, max and min
  height above the local ground, mean intensity) and a small 2D CNN.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from mtgnav.models.config import ConvSpec, ModelConfig
from mtgnav.spec import SensorSpec

_SLOPE = 0.2  # LeakyReLU negative slope, as in the released code
LOGVAR_MIN, LOGVAR_MAX = -30.0, 10.0  # latent log-variance range (exp(10) ~ 2e4)


def mlp(sizes: Sequence[int], final_activation: bool) -> nn.Sequential:
    """Linear layers ``sizes[0] -> ... -> sizes[-1]`` with LeakyReLU between (and at the end)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if final_activation or i < len(sizes) - 2:
            layers.append(nn.LeakyReLU(_SLOPE))
    return nn.Sequential(*layers)


class ConvStack(nn.Module):
    """Valid (unpadded) 2D convs with LeakyReLU, optional adaptive max pool, then flatten.

    (N, C_in, H, W) -> (N, out_features); ``out_features`` is found with a dry run.
    """

    def __init__(
        self,
        in_channels: int,
        in_shape: tuple[int, int],
        convs: Sequence[ConvSpec],
        pool: tuple[int, int] | None,
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c = in_channels
        for out, kernel, sr, sc in convs:
            layers += [nn.Conv2d(c, out, kernel, stride=(sr, sc)), nn.LeakyReLU(_SLOPE)]
            c = out
        if pool is not None:
            layers.append(nn.AdaptiveMaxPool2d(pool))
        layers.append(nn.Flatten())
        self.net = nn.Sequential(*layers)
        try:
            with torch.no_grad():
                self.out_features = self.net(torch.zeros(1, in_channels, *in_shape)).shape[1]
        except RuntimeError as e:
            raise ValueError(f"convs {list(convs)} do not fit an input of {in_shape}: {e}") from e

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def sector_columns(
    azimuths: np.ndarray, sector_deg: float, n_columns: int | None = None
) -> np.ndarray:
    """Indices (W',) of the columns within ``sector_deg`` centred ahead, in azimuth order.

    With ``n_columns`` the sector is resampled to that many columns (nearest column).
    """
    half = np.deg2rad(sector_deg) / 2 + 1e-9
    cols = np.flatnonzero(np.abs(np.angle(np.exp(1j * azimuths))) <= half)
    cols = cols[np.argsort(azimuths[cols])]
    if cols.size == 0:
        raise ValueError(f"no lidar column lies within the {sector_deg} deg front sector")
    if n_columns is not None:
        cols = cols[np.round(np.linspace(0, cols.size - 1, n_columns)).astype(np.int64)]
    return cols


def scan_poses(
    velocities: torch.Tensor, n_scans: int, scan_period: float, velocity_period: float
) -> torch.Tensor:
    """Robot pose at each scan's time in the newest robot frame, by unicycle dead reckoning.

    Reading i of V (oldest first) is held over the ``velocity_period`` that ends at its time;
    the newest reading and the newest scan are at t = 0. The velocities are integrated backwards
    (midpoint heading) and the poses linearly interpolated at the scan times.

    Args:
        velocities: (B, V, 2) (v [m/s], w [rad/s]).
    Returns:
        (B, S, 3) poses (x [m], y [m], yaw [rad]) of scans oldest first; the last is zero.
    """
    dt = velocity_period
    v = velocities[..., 0].flip(-1)  # (B, V) newest first
    w = velocities[..., 1].flip(-1)  # (B, V)
    yaw = -dt * torch.cumsum(w, -1)  # (B, V) heading after j + 1 steps back
    mid = yaw + 0.5 * dt * w  # (B, V) heading in the middle of step j
    x = -dt * torch.cumsum(v * torch.cos(mid), -1)  # (B, V)
    y = -dt * torch.cumsum(v * torch.sin(mid), -1)  # (B, V)
    back = torch.stack([x, y, yaw], -1)  # (B, V, 3)
    back = F.pad(back, (0, 0, 1, 0))  # (B, V + 1, 3) pose j * dt before now
    steps = [(n_scans - 1 - s) * scan_period / dt for s in range(n_scans)]
    lo = [min(int(np.floor(f)), back.shape[1] - 1) for f in steps]
    hi = [min(i + 1, back.shape[1] - 1) for i in lo]
    frac = torch.tensor([f - i for f, i in zip(steps, lo, strict=True)], dtype=back.dtype)
    frac = frac.to(back.device)[:, None]  # (S, 1)
    return back[:, lo] * (1 - frac) + back[:, hi] * frac  # (B, S, 3)


class ColumnSelect(nn.Module):
    """The front-sector columns (last axis) of range images: a view when they are consecutive.

    (..., W) -> (..., W').
    """

    def __init__(self, columns: np.ndarray) -> None:
        super().__init__()
        self.span = (
            (int(columns[0]), int(columns[-1]) + 1) if np.all(np.diff(columns) == 1) else None
        )
        self.register_buffer("index", torch.from_numpy(columns), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.span is not None:
            return x[..., self.span[0] : self.span[1]]
        return x.index_select(-1, self.index)


class ScanPoints(nn.Module):
    """The points of the S scans' front sector in the newest robot frame.

    Older scans are motion-compensated with ``scan_poses``; z is measured above the ground under
    the robot (sensor z + mount height). A beam without a return yields a point at infinity
    (or NaN), which every region-of-interest test rejects.
    """

    def __init__(self, cfg: ModelConfig, sensor: SensorSpec) -> None:
        super().__init__()
        self.cfg, self.sensor = cfg, sensor
        geometry = sensor.geometry()
        cols = sector_columns(geometry.azimuths, cfg.front_sector_deg)
        self.select = ColumnSelect(cols)
        dirs = torch.from_numpy(geometry.directions()[:, cols].astype(np.float32))  # (R, W', 3)
        self.register_buffer("directions", dirs.permute(2, 0, 1).contiguous(), persistent=False)

    def forward(
        self, ranges: torch.Tensor, intensity: torch.Tensor, velocities: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, S, R, W) ranges and intensity, (B, V, 2) velocities -> x, y, z [m] and
        intensity, each (B, S, R, W')."""
        sensor = self.sensor
        r = self.select(ranges)  # (B, S, R, W')
        r = torch.where(r > 0, r, torch.inf)
        dx, dy, dz = self.directions  # (R, W') each
        pose = scan_poses(velocities, ranges.shape[1], sensor.scan_period, sensor.velocity_period)
        pose = pose[..., None, None]  # (B, S, 3, 1, 1)
        c, sn = torch.cos(pose[:, :, 2]), torch.sin(pose[:, :, 2])  # (B, S, 1, 1)
        x = r * (c * dx - sn * dy) + pose[:, :, 0]  # (B, S, R, W')
        y = r * (sn * dx + c * dy) + pose[:, :, 1]  # (B, S, R, W')
        z = r * dz + sensor.mount_height  # (B, S, R, W')
        return x, y, z, self.select(intensity)


class RangeEncoder(nn.Module):
    """Convs over the front sector of the range images: (B, S, R, W) -> (B, lidar_dim).

    Channels: log(1 + r) / log(1 + max_range) of each scan (r clipped to the sensor's
    ``max_range``, 0 = no return), then the intensities when ``range_intensity``: (B, 2S, R, W').
    """

    def __init__(self, cfg: ModelConfig, sensor: SensorSpec) -> None:
        super().__init__()
        self.cfg, self.max_range = cfg, float(sensor.max_range)
        geometry = sensor.geometry()
        cols = sector_columns(geometry.azimuths, cfg.front_sector_deg, cfg.range_columns)
        self.select = ColumnSelect(cols)
        in_ch = sensor.n_scans * (2 if cfg.range_intensity else 1)
        in_shape = (len(geometry.elevations), len(cols))
        self.convs = ConvStack(in_ch, in_shape, cfg.range_convs, cfg.range_pool)
        self.head = mlp([self.convs.out_features, *cfg.lidar_hidden, cfg.lidar_dim], True)

    def forward(
        self, ranges: torch.Tensor, intensity: torch.Tensor, velocities: torch.Tensor
    ) -> torch.Tensor:
        r = self.select(ranges).clamp(0.0, self.max_range)  # (B, S, R, W')
        x = torch.log1p(r) * float(1 / np.log1p(self.max_range))
        if self.cfg.range_intensity:
            x = torch.cat([x, self.select(intensity)], 1)  # (B, 2S, R, W')
        return self.head(self.convs(x))  # (B, lidar_dim)


class PointEncoder(nn.Module):
    """PointNet over voxel-down-sampled points: (B, S, R, W) -> (B, lidar_dim).

    The points in the region of interest are grouped by ``voxel_size`` voxels, per frame and
    scan (the scans stay apart); a voxel's feature is its mean (x, y, z) / 10 m, mean intensity
    and the one-hot scan index. At most ``max_voxels`` voxels per frame, evenly spaced in
    (scan, x, y, z) order, go through a shared pointwise MLP; a max over each frame's voxels
    follows.
    """

    def __init__(self, cfg: ModelConfig, sensor: SensorSpec) -> None:
        super().__init__()
        self.cfg = cfg
        self.points = ScanPoints(cfg, sensor)
        self.cells = [
            int(np.ceil((hi - lo) / cfg.voxel_size))
            for lo, hi in (cfg.roi_x_range, cfg.roi_y_range, cfg.roi_z_range)
        ]
        self.pointwise = mlp([4 + sensor.n_scans, *cfg.point_channels], True)
        self.head = mlp([cfg.point_channels[-1], *cfg.lidar_hidden, cfg.lidar_dim], True)

    def forward(
        self, ranges: torch.Tensor, intensity: torch.Tensor, velocities: torch.Tensor
    ) -> torch.Tensor:
        cfg = self.cfg
        b, s = ranges.shape[:2]
        x, y, z, inten = self.points(ranges, intensity, velocities)  # (B, S, R, W') each
        nx, ny, nz = self.cells
        (x0, _), (y0, _), (z0, _) = cfg.roi_x_range, cfg.roi_y_range, cfg.roi_z_range
        i, j, k = ((c - lo) / cfg.voxel_size for c, lo in ((x, x0), (y, y0), (z, z0)))
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny) & (k >= 0) & (k < nz)
        i, j, k = (torch.where(inside, c, 0.0).long() for c in (i, j, k))  # voxel indices
        fs = torch.arange(b * s, device=x.device).reshape(b, s, 1, 1)  # frame-scan index
        sentinel = b * s * nx * ny * nz  # the key of every point outside the region
        key = torch.where(inside, ((fs * nx + i) * ny + j) * nz + k, sentinel).flatten()  # (P,)
        keys, inverse = torch.unique(key, return_inverse=True)  # (M + 1,) or (M,), (P,)
        feats = torch.stack([x, y, z, inten], -1).reshape(-1, 4)  # (P, 4)
        feats = torch.where(inside.reshape(-1, 1), feats, 0.0)
        sums = feats.new_zeros(len(keys), 4).index_add_(0, inverse, feats)
        count = torch.bincount(inverse, minlength=len(keys)).to(x.dtype)
        real = len(keys) - int(keys[-1] == sentinel)
        keys, mean = keys[:real], sums[:real] / count[:real, None]  # (M,), (M, 4)
        voxel_frame_scan = keys // (nx * ny * nz)  # (M,)
        frame = voxel_frame_scan // s  # (M,) non-decreasing
        per_frame = torch.bincount(frame, minlength=b)  # (B,)
        rank = torch.arange(len(keys), device=x.device) - (per_frame.cumsum(0) - per_frame)[frame]
        n = per_frame[frame]
        keep = (rank * cfg.max_voxels) // n != ((rank + 1) * cfg.max_voxels) // n  # (M,)
        feats = torch.cat([mean[:, :3] / 10.0, mean[:, 3:], F.one_hot(voxel_frame_scan % s, s)], 1)
        h = self.pointwise(feats[keep].to(x.dtype))  # (M', C)
        index = frame[keep][:, None].expand_as(h)  # (M', C)
        pooled = h.new_zeros(b, h.shape[1]).scatter_reduce(0, index, h, "amax", include_self=False)
        return self.head(pooled)  # (B, lidar_dim); a frame without points pools to 0


class BevEncoder(nn.Module):
    """Pillar grid of the motion-compensated scans and a small CNN: (B, S, R, W) -> (B, lidar_dim).

    Per scan and cell of ``bev_resolution`` over the region of interest (rows along x, columns
    along y): log(1 + point count), max and min height above the local ground (the lowest point
    of the block of ``bev_ground_cells`` x ``bev_ground_cells`` cells around it; 0 where the
    block is empty), mean intensity; 0 in empty cells. (B, 4S, Hb, Wb) into ``bev_convs``.
    """

    def __init__(self, cfg: ModelConfig, sensor: SensorSpec) -> None:
        super().__init__()
        self.cfg = cfg
        self.points = ScanPoints(cfg, sensor)
        self.shape = tuple(
            int(np.ceil((hi - lo) / cfg.bev_resolution))
            for lo, hi in (cfg.roi_x_range, cfg.roi_y_range)
        )
        self.convs = ConvStack(4 * sensor.n_scans, self.shape, cfg.bev_convs, None)
        self.head = mlp([self.convs.out_features, *cfg.lidar_hidden, cfg.lidar_dim], True)

    def _ground(self, bottom: torch.Tensor) -> torch.Tensor:
        """Block-wise minimum of the lowest heights (N, Hb, Wb), +inf where empty -> (N, Hb, Wb)."""
        g, (hb, wb) = self.cfg.bev_ground_cells, self.shape
        ph, pw = -hb % g, -wb % g
        block = F.pad(bottom, (0, pw, 0, ph), value=torch.inf)
        n = bottom.shape[0]
        block = block.reshape(n, (hb + ph) // g, g, (wb + pw) // g, g).amin((2, 4))
        hg, wg = block.shape[1:]
        ground = block[:, :, None, :, None].expand(n, hg, g, wg, g).reshape(n, hg * g, wg * g)
        ground = ground[:, :hb, :wb]
        return torch.where(torch.isfinite(ground), ground, torch.zeros_like(ground))

    def forward(
        self, ranges: torch.Tensor, intensity: torch.Tensor, velocities: torch.Tensor
    ) -> torch.Tensor:
        cfg = self.cfg
        b, s = ranges.shape[:2]
        hb, wb = self.shape
        x, y, z, inten = self.points(ranges, intensity, velocities)  # (B, S, R, W') each
        row = torch.floor((x - cfg.roi_x_range[0]) / cfg.bev_resolution)
        col = torch.floor((y - cfg.roi_y_range[0]) / cfg.bev_resolution)
        z0, z1 = cfg.roi_z_range
        inside = (row >= 0) & (row < hb) & (col >= 0) & (col < wb) & (z >= z0) & (z < z1)
        frame_scan = torch.arange(b * s, dtype=x.dtype, device=x.device).reshape(b, s, 1, 1)
        n = b * s * hb * wb  # cell n collects the points outside the region
        cell = torch.where(inside, (frame_scan * hb + row) * wb + col, n).long().flatten()
        z, inten = torch.where(inside, z, 0.0).flatten(), inten.flatten()
        count = z.new_zeros(n + 1).index_add_(0, cell, torch.ones_like(z))[:n]
        top = z.new_full((n + 1,), -torch.inf).scatter_reduce(0, cell, z, "amax")[:n]
        bottom = z.new_full((n + 1,), torch.inf).scatter_reduce(0, cell, z, "amin")[:n]
        isum = z.new_zeros(n + 1).index_add_(0, cell, inten)[:n]
        count, top, bottom, isum = (t.reshape(b * s, hb, wb) for t in (count, top, bottom, isum))
        ground = self._ground(bottom)  # (B S, Hb, Wb)
        occupied = count > 0
        channels = torch.stack(
            [
                torch.log1p(count),
                torch.where(occupied, top - ground, 0.0),
                torch.where(occupied, bottom - ground, 0.0),
                isum / count.clamp(min=1),
            ],
            1,
        )  # (B S, 4, Hb, Wb)
        return self.head(self.convs(channels.reshape(b, 4 * s, hb, wb)))  # (B, lidar_dim)


ENCODERS: dict[str, type[nn.Module]] = {
    "range": RangeEncoder,
    "points": PointEncoder,
    "bev": BevEncoder,
}


class LatentMaps(nn.Module):
    """The embedding N(mu, diag(exp(logvar))) of c and the K latents z_k drawn from it.

    - ``dlow``: one noise eps (B, L) per frame, z = mu + sigma eps, and K learned maps
      z_k = A_k(c) z + b_k(c) (DLow; paper Sec. III-B). A_k is diagonal, as in DLow and the
      released code: K L numbers per frame instead of K L^2, and the paper's latent variance
      A_k V A_k^T is then exactly diag(a_k^2 sigma^2).
    - ``sample``: a plain CVAE; K independent noises, z_k = mu + sigma eps_k, variance sigma^2.

    ``variance`` (B, K) is the mean over the L dimensions of z_k's variance, i.e. trace / L.
    """

    def __init__(self, cfg: ModelConfig, k: int) -> None:
        super().__init__()
        self.cfg, self.k = cfg, k
        self.mu = nn.Linear(cfg.cond_dim, cfg.latent_dim)
        self.logvar = nn.Linear(cfg.cond_dim, cfg.latent_dim)
        if cfg.latent == "dlow":
            self.trunk = mlp([cfg.cond_dim, *cfg.map_hidden], True)
            width = cfg.map_hidden[-1] if cfg.map_hidden else cfg.cond_dim
            self.a = nn.Linear(width, k * cfg.latent_dim)
            self.b = nn.Linear(width, k * cfg.latent_dim)

    def noise_shape(self, batch: int) -> tuple[int, ...]:
        """Shape of the standard-normal noise ``forward`` takes: (B, L) or (B, K, L)."""
        if self.cfg.latent == "dlow":
            return (batch, self.cfg.latent_dim)
        return (batch, self.k, self.cfg.latent_dim)

    def forward(
        self, c: torch.Tensor, eps: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """c (B, cond_dim), eps broadcastable to ``noise_shape`` -> mu (B, L), logvar (B, L),
        z_k (B, K, L), variance (B, K)."""
        b, k, n = c.shape[0], self.k, self.cfg.latent_dim
        mu, logvar = self.mu(c), self.logvar(c)  # (B, L)
        # Clamped so that an input far outside training (1000 rad/s) cannot overflow exp().
        logvar = logvar.clamp(LOGVAR_MIN, LOGVAR_MAX)
        var = logvar.exp()  # (B, L)
        if self.cfg.latent == "dlow":
            z = mu + var.sqrt() * eps  # (B, L)
            h = self.trunk(c)
            a = self.a(h).reshape(b, k, n)  # (B, K, L)
            z_k = a * z[:, None] + self.b(h).reshape(b, k, n)  # (B, K, L)
            variance = (a.square() * var[:, None]).mean(-1)  # (B, K)
        else:
            z_k = mu[:, None] + var.sqrt()[:, None] * eps  # (B, K, L)
            variance = var.mean(-1, keepdim=True).expand(b, k)  # (B, K)
        return mu, logvar, z_k, variance


class TrajectoryDecoder(nn.Module):
    """K trajectories from K latents: (B, K, L) x2, (B, cond_dim) -> (B, K, T, 2).

    "A decoder per latent" with one set of weights shared by the K latents, run on all B K at
    once. Per latent: condition d_k = MLP(attended z_k, c); h_0 = tanh(MLP(z_k)); a GRU with input
    (d_k, z_k) at each of the T steps (one fused ``nn.GRU`` call over a constant input, the same
    as unrolling a GRUCell T times); each state -> (dx, dy) = step_clip tanh(MLP(h_t)); the
    waypoints are the cumulative sums of the steps from (0, 0).

    Options (``ModelConfig``; the defaults are the above): ``step_head="linear"`` drops the
    tanh bound, (dx, dy) = MLP(h_t); ``decoder_input="previous"`` appends the previous waypoint
    / ``FEEDBACK_SCALE`` to the GRU input, unrolled one step at a time.
    """

    FEEDBACK_SCALE = 10.0  # [m] previous waypoints enter the GRU divided by this

    def __init__(self, cfg: ModelConfig, n_waypoints: int) -> None:
        super().__init__()
        self.cfg, self.n_waypoints = cfg, n_waypoints
        self.condition = mlp([cfg.latent_dim + cfg.cond_dim, *cfg.decoder_hidden], True)
        cond_width = cfg.decoder_hidden[-1] if cfg.decoder_hidden else cfg.latent_dim + cfg.cond_dim
        self.h0 = mlp([cfg.latent_dim, *cfg.h0_hidden, cfg.gru_hidden], False)
        feedback = 2 if cfg.decoder_input == "previous" else 0
        self.gru = nn.GRU(cond_width + cfg.latent_dim + feedback, cfg.gru_hidden, batch_first=True)
        self.out = mlp([cfg.gru_hidden, *cfg.output_hidden, 2], False)

    def _steps(self, states: torch.Tensor) -> torch.Tensor:
        """GRU states (..., H) -> steps (..., 2) [m]."""
        steps = self.out(states)
        return steps if self.cfg.step_head == "linear" else self.cfg.step_clip * torch.tanh(steps)

    def forward(self, attended: torch.Tensor, z_k: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        b, k, n = z_k.shape
        t = self.n_waypoints
        cond = torch.cat([attended, c[:, None].expand(b, k, c.shape[1])], -1)  # (B, K, L + C)
        inp = torch.cat([self.condition(cond), z_k], -1).reshape(b * k, 1, -1)  # (B K, 1, D)
        h = torch.tanh(self.h0(z_k)).reshape(1, b * k, -1)  # (1, B K, H)
        if self.cfg.decoder_input == "constant":
            states, _ = self.gru(inp.expand(b * k, t, inp.shape[-1]).contiguous(), h)  # (B K, T, H)
            return torch.cumsum(self._steps(states), 1).reshape(b, k, t, 2)  # (B, K, T, 2)
        point = inp.new_zeros(b * k, 1, 2)  # (B K, 1, 2) the origin
        points = []
        for _ in range(t):
            state, h = self.gru(torch.cat([inp, point / self.FEEDBACK_SCALE], -1), h)
            point = point + self._steps(state)  # (B K, 1, 2)
            points.append(point)
        return torch.cat(points, 1).reshape(b, k, t, 2)  # (B, K, T, 2)


class TraversabilityHead(nn.Module):
    """The robot-frame traversability grid from the condition: (B, C) -> (B, 2, H', W').

    Channel 0 is the traversable logit, channel 1 the signed distance [m] to non-traversable
    ground of each head cell (rows forward x, columns left y, as ``LocalGridConfig``). A linear
    layer to a (channels, ceil(H'/4), ceil(W'/4)) map, then two stride-2 transposed convs,
    cropped to (H', W').
    """

    def __init__(self, cond_dim: int, shape: tuple[int, int], channels: int) -> None:
        super().__init__()
        self.shape = shape
        self.seed = (channels, -(-shape[0] // 4), -(-shape[1] // 4))
        self.linear = nn.Sequential(
            nn.Linear(cond_dim, int(np.prod(self.seed))), nn.LeakyReLU(_SLOPE)
        )
        self.up = nn.Sequential(
            nn.ConvTranspose2d(channels, channels, 4, stride=2, padding=1),
            nn.LeakyReLU(_SLOPE),
            nn.ConvTranspose2d(channels, 2, 4, stride=2, padding=1),
        )

    def forward(self, c: torch.Tensor) -> torch.Tensor:
        x = self.linear(c).reshape(c.shape[0], *self.seed)
        h, w = self.shape
        return self.up(x)[:, :, :h, :w]  # (B, 2, H', W')
