"""Implicit-PDF's grid logits without evaluating the rotations that cannot matter (branch and bound).

Implicit-PDF scores rotation ``j`` of the grid as ``head(relu(v + q_j))`` with ``v = A x`` (the
image) and ``q_j = B enc(R_j)`` (the same for every image). A trained model puts almost all of a
box's mass on a few hundred of the 4,608 level-2 rotations; the others lie tens to hundreds of
nats below the best. So the grid's ``q_j`` are grouped twice by k-means in query space (fine
groups of about 8 rotations, coarse groups of about 8 fine ones), and per box:

1. interval arithmetic through the head gives an upper bound of the logits in each coarse group
   from the per-unit minimum and maximum of its ``q_j``;
2. the rotations of the coarse group with the highest bound are evaluated: their best logit is a
   lower bound ``lb`` of the box's best;
3. fine groups inside coarse groups whose bound is below ``lb - PRUNE_NATS`` are dropped, the
   others bounded in turn, and the rotations of the fine groups left are evaluated exactly.

Every logit more than ``PRUNE_NATS`` below the box's best is returned as ``-inf`` (also the ones
that were evaluated), so the result does not depend on the grouping: the softmax equals that of
the full evaluation with every rotation of weight below ``e^-PRUNE_NATS`` of the best's (about
1e-13) set to 0, at most ``N e^-30`` (5e-10 on the level-2 grid) of the mass, and elsewhere
equal up to float32 rounding (about 1e-6 relative).

Measured on the shipped checkpoints and synthetic val crops: the synth-usv model (head 256-256)
leaves about 400 of 4,608 level-2 rotations to evaluate and its grid distribution costs a third
of the full evaluation's CPU time; the synth-uav model (128-128), with broader distributions,
about 10 % less (docs/performance.md, "Single-image models").
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
import torch.nn.functional as F

#: Logits this far (nats) below a box's best are returned as ``-inf``.
PRUNE_NATS = 30.0
#: Rotations per fine group, fine groups per coarse group (k-means targets).
GROUP_SIZE = 8
KMEANS_ITERATIONS = 10


@dataclass
class Groups:
    """One grouping level: members of group ``g`` are ``order[start[g] : start[g] + size[g]]``."""

    order: torch.Tensor        # (n,) long: member indices sorted by group
    start: torch.Tensor        # (G,) long
    size: torch.Tensor         # (G,) long
    lo: torch.Tensor           # (G, H) per-unit minimum of the members' query vectors
    hi: torch.Tensor           # (G, H) per-unit maximum


@dataclass
class GridGroups:
    """The two groupings of a grid's query vectors (see the module docstring)."""

    fine: Groups               # groups of rotations
    coarse: Groups             # groups of fine groups ...
    coarse_cells: Groups       # ... and the same coarse groups as groups of rotations
    coarse_of_fine: torch.Tensor   # (G_fine,) long


def kmeans_labels(x: torch.Tensor, k: int, iterations: int = KMEANS_ITERATIONS) -> torch.Tensor:
    """Lloyd's k-means of the rows of ``x`` (deterministic: started from evenly spaced rows);
    labels 0..G-1 with empty clusters dropped."""
    k = max(1, min(int(k), x.shape[0]))
    centres = x[torch.linspace(0, x.shape[0] - 1, k).round().long()].clone()
    x2 = (x * x).sum(1, keepdim=True)
    labels = torch.zeros(x.shape[0], dtype=torch.long)
    for _ in range(iterations):
        labels = (x2 - 2 * x @ centres.T + (centres * centres).sum(1)[None]).argmin(1)
        sums = torch.zeros_like(centres).index_add_(0, labels, x)
        count = torch.bincount(labels, minlength=k)
        full = count > 0
        centres[full] = sums[full] / count[full, None].to(x.dtype)
    return torch.unique(labels, return_inverse=True)[1]


def _groups(labels: torch.Tensor, lo_rows: torch.Tensor, hi_rows: torch.Tensor) -> Groups:
    n_groups = int(labels.max()) + 1
    order = torch.argsort(labels, stable=True)
    size = torch.bincount(labels, minlength=n_groups)
    start = torch.cumsum(size, 0) - size
    h = lo_rows.shape[1]
    idx = labels[:, None].expand(-1, h)
    lo = torch.full((n_groups, h), float("inf"), dtype=lo_rows.dtype).scatter_reduce(0, idx, lo_rows, "amin")
    hi = torch.full((n_groups, h), float("-inf"), dtype=hi_rows.dtype).scatter_reduce(0, idx, hi_rows, "amax")
    return Groups(order, start, size, lo, hi)


def group_grid(q: torch.Tensor) -> GridGroups:
    """The groupings of a grid's query vectors ``q`` (N, H) (CPU float32)."""
    q = q.detach().float().cpu()
    fine_of = kmeans_labels(q, q.shape[0] // GROUP_SIZE)
    fine = _groups(fine_of, q, q)
    centres = torch.zeros_like(fine.lo).index_add_(0, fine_of, q) / fine.size[:, None].to(q.dtype)
    coarse_of_fine = kmeans_labels(centres, centres.shape[0] // GROUP_SIZE)
    coarse = _groups(coarse_of_fine, fine.lo, fine.hi)
    coarse_cells = _groups(coarse_of_fine[fine_of], q, q)
    return GridGroups(fine, coarse, coarse_cells, coarse_of_fine)


def _expand(rows: torch.Tensor, groups: torch.Tensor, g: Groups):
    """Pairs (row, member) for every member of every ``(rows[i], groups[i])`` pair."""
    count = g.size[groups]
    rep = torch.repeat_interleave(rows, count)
    first = torch.repeat_interleave(g.start[groups], count)
    offset = torch.arange(int(count.sum())) - torch.repeat_interleave(torch.cumsum(count, 0) - count, count)
    return rep, g.order[first + offset]


def _linears(head: nn.Sequential) -> list[nn.Linear]:
    """The head's linear layers, checking it is ``(Linear, ReLU)* Linear(., 1)``."""
    mods = list(head)
    lin = mods[0::2]
    if (not all(isinstance(m, nn.Linear) for m in lin) or not all(isinstance(m, nn.ReLU) for m in mods[1::2])
            or lin[-1].out_features != 1):
        raise ValueError("the head is not (Linear, ReLU)* Linear(., 1)")
    return lin


def upper_bound(head: nn.Sequential, h_lo: torch.Tensor, h_hi: torch.Tensor) -> torch.Tensor:
    """Upper bound of ``head(h)`` (P,) over every ``h`` with ``h_lo <= h <= h_hi`` (P, H): interval
    arithmetic (centre and radius) through each linear layer and ReLU."""
    lin = _linears(head)
    for layer in lin[:-1]:
        centre, radius = (h_lo + h_hi) * 0.5, (h_hi - h_lo) * 0.5
        zc = F.linear(centre, layer.weight, layer.bias)
        zr = F.linear(radius, layer.weight.abs())
        h_lo, h_hi = F.relu(zc - zr), F.relu(zc + zr)
    w = lin[-1].weight[0]
    return h_hi @ w.clamp(min=0) + h_lo @ w.clamp(max=0) + lin[-1].bias[0]


def _bound(head, v, rows, g: Groups, groups):
    return upper_bound(head, F.relu(v[rows] + g.lo[groups]), F.relu(v[rows] + g.hi[groups]))


def pruned_logits(head: nn.Sequential, v: torch.Tensor, q: torch.Tensor, groups: GridGroups,
                  margin: float = PRUNE_NATS) -> torch.Tensor:
    """Logits (B, N) of ``head(relu(v_b + q_j))`` for image parts ``v`` (B, H) and grid queries ``q``
    (N, H), with every logit more than ``margin`` below its row's best set to ``-inf``."""
    b_all = torch.arange(v.shape[0])
    n_coarse = groups.coarse.size.shape[0]
    rows = b_all.repeat_interleave(n_coarse)
    ub_coarse = _bound(head, v, rows, groups.coarse, torch.arange(n_coarse).repeat(v.shape[0])).view(-1, n_coarse)
    best = ub_coarse.argmax(1)
    out = torch.full((v.shape[0], q.shape[0]), float("-inf"), dtype=v.dtype)
    r1, c1 = _expand(b_all, best, groups.coarse_cells)
    out[r1, c1] = head(F.relu(v[r1] + q[c1]))[:, 0]
    lb = out.max(1).values - margin
    open_coarse = ub_coarse > lb[:, None]
    open_coarse[b_all, best] = False                    # evaluated already
    r2, f2 = open_coarse[:, groups.coarse_of_fine].nonzero(as_tuple=True)
    keep = _bound(head, v, r2, groups.fine, f2) > lb[r2]
    r3, c3 = _expand(r2[keep], f2[keep], groups.fine)
    out[r3, c3] = head(F.relu(v[r3] + q[c3]))[:, 0]
    return out.masked_fill(out < out.max(1, keepdim=True).values - margin, float("-inf"))
