"""The training loss: a weighted sum of pure, batched terms (paper Sec. III-C).

Shapes: B batch, K generated paths, G ground-truth paths (padded; ``gt_mask`` (B, G) marks the
valid ones, at least one per sample), T waypoints (origin excluded; every valid ground-truth
path has all T), L latent size. Distances are in metres.

Every term is computed for every sample of the batch (the released code computed its
coverage-diversity term for one sample per batch only) and averaged over the batch with each
frame weighing the same.

``batch["dist_field"]`` (B, H, W) must be a SIGNED distance field on the ``LocalGridConfig``
grid: the distance [m] from each cell centre to the nearest non-traversable cell, and inside
non-traversable ground minus the distance to the nearest traversable cell. An unsigned field is
0 everywhere inside obstacles, so a waypoint there gets no gradient out of them.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment

from mtgnav.metrics import iou_region
from mtgnav.metrics_torch import pairwise_hausdorff, traversable_iou_counts
from mtgnav.models.config import LossConfig
from mtgnav.models.model import ModelOutput
from mtgnav.world.localgrid import LocalGridConfig


def _masked_frame_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over the valid entries of each frame, then over frames: (B, N), (B, N) -> ()."""
    w = mask.to(values.dtype)
    return ((values * w).sum(-1) / w.sum(-1).clamp(min=1.0)).mean()


def mean_waypoint_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Index-aligned mean Euclidean waypoint distance (ADE) of every pair.

    a: (B, N, T, 2), b: (B, M, T, 2) -> (B, N, M).
    """
    return torch.linalg.vector_norm(a[:, :, None] - b[:, None], dim=-1).mean(-1)  # (B, N, M)


def nearest_generated(dist: torch.Tensor) -> torch.Tensor:
    """Index (B, G) of the generated path nearest to each ground truth; dist (B, G, K).

    Taken without gradient: the assignment is a choice, not a function to differentiate.
    """
    with torch.no_grad():
        return dist.argmin(-1)


def unique_assignment(dist: torch.Tensor, gt_mask: torch.Tensor) -> torch.Tensor:
    """Index (B, G) of a distinct generated path for each valid ground truth; dist (B, G, K).

    The assignment of least total distance (Hungarian, ``scipy.optimize.linear_sum_assignment``)
    among one-to-one matchings: unlike ``nearest_generated``, two ground-truth paths never share
    one generated path, which would be trained to their average while another path idles.
    Frames with more valid ground truths than K match K of them; the rest take their nearest.
    Padding entries keep their nearest (they are masked out by every term). No gradient.
    """
    with torch.no_grad():
        out = dist.argmin(-1)
        d, valid = dist.detach().cpu().numpy(), gt_mask.cpu().numpy()
        fixed = out.cpu().numpy()
        for b in range(d.shape[0]):
            rows = np.flatnonzero(valid[b])
            if len(rows) == 0:
                continue
            r, c = linear_sum_assignment(d[b, rows])
            fixed[b, rows[r]] = c
        return torch.as_tensor(fixed, device=dist.device)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, diag(exp(logvar))) || N(0, I)) summed over L, mean over the batch (the paper's
    L_CVAE, first term). mu, logvar: (B, L) -> ()."""
    return (-0.5 * (1 + logvar - mu.square() - logvar.exp()).sum(-1)).mean()


def reconstruction_loss(
    dist: torch.Tensor, nearest: torch.Tensor, gt_mask: torch.Tensor
) -> torch.Tensor:
    """Distance of each valid ground truth to its nearest generated path (the paper's L_CVAE).

    The gather passes gradient to that nearest path only. With ``dist`` the average Hausdorff
    distance this is the paper's coverage loss; with the ADE it is the classic min-of-K loss.

    dist: (B, G, K); nearest: (B, G); gt_mask: (B, G) -> () mean over valid g, then frames.
    """
    d = dist.gather(-1, nearest[..., None])[..., 0]  # (B, G)
    return _masked_frame_mean(d, gt_mask)


def final_point_loss(
    gen: torch.Tensor, gt: torch.Tensor, nearest: torch.Tensor, gt_mask: torch.Tensor
) -> torch.Tensor:
    """Distance between each valid ground truth's endpoint and the endpoint of the generated
    path assigned to it (``nearest``, the reconstruction's assignment), Sec. III-C.

    gen: (B, K, T, 2); gt: (B, G, T, 2); nearest, gt_mask: (B, G) -> ().
    """
    end = gen[:, :, -1].gather(1, nearest[..., None].expand(-1, -1, 2))  # (B, G, 2)
    d = torch.linalg.vector_norm(end - gt[:, :, -1], dim=-1)  # (B, G)
    return _masked_frame_mean(d, gt_mask)


def effective_mask(nearest: torch.Tensor, gt_mask: torch.Tensor, k: int) -> torch.Tensor:
    """(B, K) bool: generated paths that are the nearest one to some valid ground truth."""
    eff = torch.zeros(nearest.shape[0], k + 1, dtype=torch.bool, device=nearest.device)
    return eff.scatter(1, torch.where(gt_mask, nearest, k), True)[:, :k]  # padding -> column k


def mtg_diversity_loss(
    gen: torch.Tensor, nearest: torch.Tensor, gt_mask: torch.Tensor
) -> torch.Tensor:
    """MTG's diversity term L_D (Sec. III-C): push effective paths apart, pull redundant ones in.

    Effective paths tau_c are those nearest to some ground truth, the others are redundant
    tau_o. Per frame: mean over pairs of distinct effective paths of exp(-d(tau_c_i, tau_c_j)),
    plus mean over redundant paths of log(1 + d(tau_o, tau_c*)), tau_c* the effective path
    nearest to tau_o, held fixed (the pull moves the redundant path only). d is the mean
    waypoint distance. Departure from the paper: it writes exp(+d) for the pull, which grows
    without bound and dwarfs every other term for a far redundant path; log(1 + d) pulls the
    same way with a gradient bounded by 1.

    gen: (B, K, T, 2); nearest, gt_mask: (B, G) -> ().
    """
    k = gen.shape[1]
    eff = effective_mask(nearest, gt_mask, k)  # (B, K)
    upper = torch.ones(k, k, dtype=torch.bool, device=gen.device).triu(1)  # (K, K)
    pairs = eff[:, :, None] & eff[:, None, :] & upper  # (B, K, K)
    push = torch.exp(-mean_waypoint_distance(gen, gen))  # (B, K, K)
    push = _masked_frame_mean(push.flatten(1), pairs.flatten(1))
    to_fixed = mean_waypoint_distance(gen, gen.detach())  # (B, K, K) redundant i to effective j
    to_fixed = torch.where(eff[:, None, :], to_fixed, torch.inf).amin(-1)  # (B, K)
    redundant = ~eff
    pull = torch.log1p(torch.where(redundant, to_fixed, torch.zeros_like(to_fixed)))  # (B, K)
    return push + _masked_frame_mean(pull, redundant)


def dlow_diversity_loss(gen: torch.Tensor, sigma: float) -> torch.Tensor:
    """DLow's diversity loss: mean over pairs of paths of exp(-|tau_i - tau_j|^2 / sigma), the
    distance taken between the flattened (T x 2) paths (Yuan & Kitani 2020).

    gen: (B, K, T, 2); sigma [m^2] -> (); lower is more diverse.
    """
    k = gen.shape[1]
    flat = gen.flatten(2)  # (B, K, 2T)
    sq = (flat[:, :, None] - flat[:, None]).square().sum(-1)  # (B, K, K)
    i, j = torch.triu_indices(k, k, 1, device=gen.device)
    return torch.exp(-sq[:, i, j] / sigma).mean()


def densify(gen: torch.Tensor, n: int) -> torch.Tensor:
    """n points per segment of each path from the origin: (B, K, T, 2) -> (B, K, T n, 2).

    Segment t runs from waypoint t - 1 (the origin for t = 0) to waypoint t; its points sit at
    fractions 1/n, ..., n/n (so the waypoints themselves are included, the fixed origin not).
    """
    b, k, t, _ = gen.shape
    pts = F.pad(gen, (0, 0, 1, 0))  # (B, K, T + 1, 2)
    frac = torch.arange(1, n + 1, dtype=gen.dtype, device=gen.device) / n  # (n,)
    start, step = pts[:, :, :-1, None], (pts[:, :, 1:] - pts[:, :, :-1])[:, :, :, None]
    return (start + frac[:, None] * step).reshape(b, k, t * n, 2)  # (B, K, T n, 2)


def sample_grid(field: torch.Tensor, points: torch.Tensor, grid: LocalGridConfig) -> torch.Tensor:
    """Bilinear, differentiable samples of a local-grid field at robot-frame points.

    Row i of ``field`` is at x = x0 + (i + 0.5) res, column j at y = y0 + (j + 0.5) res, so the
    grid's outer edges map to -1 and +1 of ``grid_sample`` with ``align_corners=False``. Points
    off the grid take the border value.

    field: (B, H, W); points: (B, K, N, 2) (x, y) [m] -> (B, K, N).
    """
    h, w = field.shape[-2:]
    if (h, w) != grid.shape:
        raise ValueError(
            f"dist_field is {h} x {w}, the local grid {grid.shape[0]} x {grid.shape[1]}"
        )
    rows, cols = grid.frame.row_col(points)  # continuous; the grid spans [0, h) x [0, w)
    u, v = 2 * cols / w - 1, 2 * rows / h - 1
    out = F.grid_sample(
        field[:, None],
        torch.stack([u, v], -1),
        mode="bilinear",
        padding_mode="border",
        align_corners=False,
    )  # (B, 1, K, N)
    return out[:, 0]


def traversability_loss(
    gen: torch.Tensor, sdf: torch.Tensor, grid: LocalGridConfig, margin: float, samples: int
) -> torch.Tensor:
    """Mean hinge max(0, margin - sdf) at ``samples`` points per segment of every path.

    Replaces the paper's L_c = exp(1 - clip(mean_n d(C, p_n), 0, 1)) (Sec. III-C), whose clip,
    like the released code's integer pixel look-up, leaves no gradient inside obstacles. With a
    signed field the hinge's gradient is the field's, pointing out of the obstacle, everywhere
    the clearance is below ``margin``.

    gen: (B, K, T, 2); sdf: (B, H, W) signed [m] -> ().
    """
    d = sample_grid(sdf, densify(gen, samples), grid)  # (B, K, T n)
    return F.relu(margin - d).mean()


def head_target(sdf: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """The local grid's signed distance averaged over each cell of a head grid of ``shape``
    (the local grid pooled by an integer stride): (B, H, W) -> (B, H', W') [m]."""
    h, w = sdf.shape[-2:]
    if h % shape[0] or w % shape[1] or h // shape[0] != w // shape[1]:
        raise ValueError(f"a {shape} head grid does not pool the {h} x {w} local grid")
    return F.avg_pool2d(sdf[:, None], h // shape[0])[:, 0]


def head_loss(pred: torch.Tensor, sdf: torch.Tensor, clip: float) -> torch.Tensor:
    """The traversability head's term: per head cell, the binary cross-entropy of the
    traversable logit against (target distance > 0) plus the L1 error [m] of the signed
    distance against the target clipped to +-``clip``; the target is ``head_target`` of the
    local grid.

    pred: (B, 2, H', W') logit and distance; sdf: (B, H, W) signed [m] -> ().
    """
    target = head_target(sdf, tuple(pred.shape[-2:]))  # (B, H', W')
    bce = F.binary_cross_entropy_with_logits(pred[:, 0], (target > 0).to(pred.dtype))
    l1 = (pred[:, 1] - target.clamp(-clip, clip)).abs().mean()
    return bce + l1


def head_metrics(
    pred: torch.Tensor, sdf: torch.Tensor, head_grid: LocalGridConfig
) -> dict[str, torch.Tensor]:
    """Sums behind the head's IoU over a batch: ``head_intersection`` and ``head_union``, the
    traversable-class cell counts within 15 m ahead (``metrics.iou_region``) of the predicted
    (logit > 0) and true (``head_target`` > 0) grids. pred (B, 2, H', W'); sdf (B, H, W)."""
    target = head_target(sdf.to(pred.dtype), tuple(pred.shape[-2:])) > 0
    region = torch.as_tensor(iou_region(head_grid.frame), device=pred.device)
    inter, union = traversable_iou_counts(pred[:, 0] > 0, target, region)
    return {"head_intersection": inter.sum().double(), "head_union": union.sum().double()}


def compute_loss(
    out: ModelOutput, batch: dict[str, torch.Tensor], cfg: LossConfig, grid: LocalGridConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """The total loss and the unweighted value of each computed term (plus "total").

    Reads batch["gt_paths"] (B, G, T, 2), batch["gt_mask"] (B, G) and, for the traversability
    term and the traversability head's, batch["dist_field"] (B, H, W), which must be signed
    (see the module docstring).
    """
    gen = out.trajectories  # (B, K, T, 2)
    gt, mask = batch["gt_paths"].to(gen.dtype), batch["gt_mask"].bool()
    if gt.shape[-2] != gen.shape[-2]:
        raise ValueError(f"ground truth has {gt.shape[-2]} waypoints, the model {gen.shape[-2]}")
    terms: dict[str, tuple[float, torch.Tensor]] = {}
    if cfg.kl > 0:
        terms["kl"] = (cfg.kl, kl_divergence(out.mu, out.logvar))
    needs_assignment = cfg.reconstruction > 0 or cfg.final > 0
    needs_assignment |= cfg.diversity > 0 and cfg.diversity_mode == "mtg"
    if needs_assignment:
        if cfg.reconstruction_mode == "coverage":
            dist = pairwise_hausdorff(gt, gen)  # (B, G, K) average Hausdorff (Eq. hausdorff)
        else:
            dist = mean_waypoint_distance(gt, gen)  # (B, G, K)
        if cfg.assignment == "unique":
            nearest = unique_assignment(dist, mask)  # (B, G)
        else:
            nearest = nearest_generated(dist)  # (B, G)
        if cfg.reconstruction > 0:
            terms["reconstruction"] = (cfg.reconstruction, reconstruction_loss(dist, nearest, mask))
        if cfg.final > 0:
            terms["final"] = (cfg.final, final_point_loss(gen, gt, nearest, mask))
    if cfg.diversity > 0 and cfg.diversity_mode == "mtg":
        terms["diversity"] = (cfg.diversity, mtg_diversity_loss(gen, nearest, mask))
    elif cfg.diversity > 0 and cfg.diversity_mode == "dlow":
        terms["diversity"] = (cfg.diversity, dlow_diversity_loss(gen, cfg.dlow_sigma))
    if cfg.traversability > 0:
        sdf = batch["dist_field"].to(gen.dtype)
        value = traversability_loss(
            gen, sdf, grid, cfg.traversability_margin, cfg.traversability_samples
        )
        terms["traversability"] = (cfg.traversability, value)
    if cfg.head > 0 and out.traversability is not None:
        sdf = batch["dist_field"].to(out.traversability.dtype)
        terms["head"] = (cfg.head, head_loss(out.traversability, sdf, cfg.head_sdf_clip))
    total = sum((w * v for w, v in terms.values()), gen.new_zeros(()))
    logs = {name: float(v.detach()) for name, (_, v) in terms.items()}
    logs["total"] = float(total.detach())
    return total, logs
