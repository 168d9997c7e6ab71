"""Single-image pose distributions over SO(3): HyperPosePDF and Implicit-PDF (torch).

Both map an image crop (uint8 RGB; 64 x 64 in the CPU configs) through a backbone
(:mod:`boatbench.baselines.backbones`: the small strided ResNet, or torchvision's ResNet-18/50/101)
to a feature vector and score query rotations with an implicit function ``f(x, R)`` (an unnormalised log-probability).
Evaluated over an equivolumetric grid of N rotations (:mod:`boatbench.baselines.so3_grid`) and
softmax-normalised, ``p_i`` is the probability of grid cell i and ``p_i * N / pi^2`` the density.

* :class:`HyperPosePDF` (Hoefer et al., WACV 2023): the backbone is a hypernetwork that predicts
  all weights of a one-hidden-layer network ``enc(R) -> relu(W1 enc + b1) -> w2 . h + b2``.
* :class:`ImplicitPDF` (Murphy et al., ICML 2021): ``relu(A feat + B enc(R))`` then an MLP.

``enc(R)``: the flattened 3 x 3 matrix, each entry encoded as ``sin(2^f r), cos(2^f r)`` for
``f = 0 .. F-1`` (Implicit-PDF's positional encoding). Training maximises the log density of the
true rotation on a randomly rotated coarse grid that contains it (Implicit-PDF's scheme).
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import torch
from torch import nn
import torch.nn.functional as F

from boatbench.baselines import pruned_grid, so3_grid
from boatbench.baselines.backbones import (PIXEL_MEAN, PIXEL_STD, SmallResNet,  # noqa: F401 (re-exported)
                                           build_backbone, load_backbone_weights)

def set_threads(n: int | None = None) -> int:
    """Set torch's CPU threads: ``n``, else ``$BOATBENCH_TORCH_THREADS``, else 1; at most 2.

    One thread is the default: on a shared machine, two spinning threads per process slow
    training down by up to ten times; on an idle two-core machine 2 is about 1.6 times faster.
    """
    import os

    if n is None:
        n = int(os.environ.get("BOATBENCH_TORCH_THREADS", "1") or 1)
    n = max(1, min(int(n), 2))
    torch.set_num_threads(n)
    return n


def predict_workers(n: int | None = None) -> int:
    """Threads for :func:`predict`: ``n``, else ``$BOATBENCH_PREDICT_WORKERS``, else the CPUs this
    process may use. Torch releases the GIL inside its kernels, so batches run side by side."""
    import os

    if n is None:
        n = os.environ.get("BOATBENCH_PREDICT_WORKERS") or (
            len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
    return max(1, int(n))


@contextlib.contextmanager
def flushed_denormals():
    """Flush denormal floats to zero inside the block (training and inference), restore after.

    Denormals in the implicit heads made Implicit-PDF training up to 3 times slower on CPU. The
    flag is the CPU's, so it is process-wide: it is switched off again on exit, because numpy
    code elsewhere (and hypothesis's subnormal checks) rely on IEEE-754 gradual underflow.
    """
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


@contextlib.contextmanager
def deterministic_inference(threads: int = 1):
    """Inside the block torch computes bit-reproducibly on the CPU: ``threads`` intra-op threads
    (a float32 matrix product's reduction order depends on the thread count: 1 and 2 threads give
    different last bits, and the refinement can turn those into yaws 0.1 degrees apart), torch's
    deterministic algorithms, denormals flushed (:func:`flushed_denormals`). Restored on exit."""
    prev_threads, prev_det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(int(threads))
    torch.use_deterministic_algorithms(True)
    try:
        with flushed_denormals():
            yield
    finally:
        torch.use_deterministic_algorithms(prev_det)
        torch.set_num_threads(prev_threads)


# --- rotation encoding ---------------------------------------------------------------------------

def encode_rotations(R: torch.Tensor, n_freq: int) -> torch.Tensor:
    """(..., 3, 3) -> (..., 18 * n_freq): sin/cos of ``2^f`` times each matrix entry."""
    flat = R.reshape(*R.shape[:-2], 9)
    if n_freq == 0:
        return flat
    freqs = 2.0 ** torch.arange(n_freq, dtype=flat.dtype, device=flat.device)
    x = flat[..., None, :] * freqs[:, None]                         # (..., F, 9)
    return torch.cat([torch.sin(x), torch.cos(x)], -1).reshape(*R.shape[:-2], 18 * n_freq)


def enc_dim(n_freq: int) -> int:
    return 9 if n_freq == 0 else 18 * n_freq


#: Grid rotations scored at once per image block in :meth:`PoseDistributionModel.grid_probs`.
QUERY_CHUNK = 32768

# --- heads ---------------------------------------------------------------------------------------

class PoseDistributionModel(nn.Module):
    """Common part: backbone, grids, loss, distribution and point estimate. Subclasses score rotations."""

    name = "base"

    def __init__(self, *, backbone: str = "small", widths=(16, 32, 64, 128), n_freq: int = 3,
                 train_level: int = 1, eval_level: int = 3):
        super().__init__()
        self.backbone_name = str(backbone)
        self.backbone = build_backbone(self.backbone_name, widths)
        self.n_freq = int(n_freq)
        self.train_level = int(train_level)
        self.eval_level = int(eval_level)
        self._grid_cache: dict[int, torch.Tensor] = {}

    # Subclasses implement prepare(enc) (the image-independent part of scoring the queries) and
    # score(feat (B, C), prepared (Q, .) shared or (B, Q, .) per example) -> logits (B, Q).
    def prepare(self, enc: torch.Tensor) -> torch.Tensor:
        return enc

    def score(self, feat: torch.Tensor, prepared: torch.Tensor) -> torch.Tensor:  # pragma: no cover
        raise NotImplementedError

    def logits(self, feat: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
        """Unnormalised log-probabilities: R (Q, 3, 3) shared or (B, Q, 3, 3) per example -> (B, Q)."""
        return self.score(feat, self.prepare(encode_rotations(R, self.n_freq)))

    def grid(self, level: int, device=None) -> torch.Tensor:
        """The level-``level`` SO(3) grid (N, 3, 3) float32, on ``device`` (default: the CPU)."""
        device = torch.device("cpu") if device is None else torch.device(device)
        g = self._grid_cache.get((level, device))
        if g is None:
            cpu = self._grid_cache.get((level, torch.device("cpu")))
            if cpu is None:
                cpu = torch.from_numpy(np.ascontiguousarray(so3_grid.so3_grid(level), dtype=np.float32))
                self._grid_cache[(level, torch.device("cpu"))] = cpu
            g = self._grid_cache[(level, device)] = cpu.to(device)
        return g

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    def forward(self, images, R_true, generator=None) -> torch.Tensor:
        """The training loss (so that DistributedDataParallel wraps the model's forward)."""
        return self.loss(images, R_true, generator)

    def features(self, images: torch.Tensor) -> torch.Tensor:
        return self.backbone(images)

    def log_density_of(self, images: torch.Tensor, R_true: torch.Tensor,
                       generator: torch.Generator | None = None) -> torch.Tensor:
        """Training objective: log density (per unit Haar volume) of ``R_true`` (B, 3, 3).

        The coarse train grid is rotated by a random rotation per batch and then, per example,
        right-multiplied so that its last element equals the true rotation (Implicit-PDF).
        """
        feat = self.features(images)
        # the query rotations in float32 also under mixed precision (fp16 rotations are off by 1e-3)
        with torch.autocast(images.device.type, enabled=False):
            G = self.grid(self.train_level, images.device)
            q = torch.randn(4, generator=generator)
            S = _quat_to_matrix(q / q.norm()).to(G)
            G = S @ G
            delta = G[-1].transpose(0, 1) @ R_true.float()              # (B, 3, 3)
            queries = torch.einsum("qij,bjk->bqik", G, delta)          # (B, Q, 3, 3); last = R_true
        lg = self.logits(feat, queries)
        logp = torch.log_softmax(lg.float(), dim=-1)[:, -1]
        return logp + math.log(G.shape[0] / so3_grid.SO3_VOLUME)

    def loss(self, images, R_true, generator=None) -> torch.Tensor:
        """Mean negative log likelihood (nats) of the true rotations."""
        return -self.log_density_of(images, R_true, generator).mean()

    @torch.no_grad()
    def grid_probs(self, images: torch.Tensor, level: int | None = None, chunk: int = 16):
        """Softmax probabilities over the eval grid: (B, N), and the image features."""
        level = self.eval_level if level is None else level
        images = images.to(self.device)
        prepared = self.prepare(encode_rotations(self.grid(level, self.device), self.n_freq))
        feats, probs = [], []
        q = prepared.shape[0]
        for i in range(0, images.shape[0], chunk):
            f = self.features(images[i:i + chunk])
            probs.append(torch.softmax(self.grid_logits(f, prepared, level), dim=-1))
            feats.append(f)
        return torch.cat(probs), torch.cat(feats)

    def grid_logits(self, feat: torch.Tensor, prepared: torch.Tensor, level: int) -> torch.Tensor:
        """Logits (B, Q) of the level-``level`` grid whose prepared queries are ``prepared``."""
        q = prepared.shape[0]
        if q <= QUERY_CHUNK:
            return self.score(feat, prepared)
        # large grids (L >= 4) in blocks of queries, to bound memory
        return torch.cat([self.score(feat, prepared[j:j + QUERY_CHUNK]) for j in range(0, q, QUERY_CHUNK)], 1)

    def refine(self, feat: torch.Tensor, R0: torch.Tensor, steps: int = 10, step_rad: float = 0.05):
        """Gradient ascent on ``f(x, R)`` from ``R0`` (B, 3, 3), projecting back to SO(3) by SVD.

        Each step moves along the normalised Euclidean gradient and keeps the move only where the
        score went up; the step halves otherwise (so the result never scores below the start).
        """
        R = R0.clone()
        feat = feat.detach()
        eta = torch.full((R.shape[0],), step_rad, device=R.device)
        with torch.no_grad():
            best = self.logits_pairwise(feat, R)
        for _ in range(steps):
            Rv = R.clone().requires_grad_(True)
            score = self.logits_pairwise(feat, Rv)
            (g,) = torch.autograd.grad(score.sum(), Rv)
            with torch.no_grad():
                gn = g / g.flatten(1).norm(dim=1).clamp_min(1e-12)[:, None, None]
                cand = project_to_so3(R + eta[:, None, None] * gn)
                s = self.logits_pairwise(feat, cand)
                ok = s > best
                R = torch.where(ok[:, None, None], cand, R)
                best = torch.where(ok, s, best)
                eta = torch.where(ok, eta, eta / 2)
        return R.detach()

    def logits_pairwise(self, feat: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
        """Score one rotation per image: feat (B, C), R (B, 3, 3) -> (B,)."""
        return self.logits(feat, R[:, None])[:, 0]


class HyperPosePDF(PoseDistributionModel):
    """The backbone feature predicts the weights of ``enc(R) -> hidden (relu) -> logit``."""

    name = "hyperposepdf"

    def __init__(self, *, hidden: int = 64, hyper_hidden: int = 0, **kw):
        super().__init__(**kw)
        self.hidden = int(hidden)
        d, h = enc_dim(self.n_freq), self.hidden
        self._shapes = (d * h, h, h, 1)
        n_out = sum(self._shapes)
        # hyper_hidden > 0: one hidden ReLU layer between the feature and the predicted weights.
        self.hyper_in = (nn.Sequential(nn.Linear(self.backbone.out_dim, int(hyper_hidden)), nn.ReLU())
                         if hyper_hidden else nn.Identity())
        self.hyper = nn.Linear(int(hyper_hidden) or self.backbone.out_dim, n_out)
        # The bias holds a well-scaled shared target network; the feature-dependent part starts small.
        with torch.no_grad():
            self.hyper.weight.mul_(0.1)
            w1 = torch.randn(d, h) * math.sqrt(2.0 / d)
            w2 = torch.randn(h) * math.sqrt(1.0 / h)
            self.hyper.bias.copy_(torch.cat([w1.reshape(-1), torch.zeros(h), w2, torch.zeros(1)]))

    def target_weights(self, feat):
        d, h = enc_dim(self.n_freq), self.hidden
        w = self.hyper(self.hyper_in(feat))
        W1, b1, w2, b2 = torch.split(w, self._shapes, dim=-1)
        return W1.view(-1, d, h), b1, w2, b2

    def score(self, feat, e):
        W1, b1, w2, b2 = self.target_weights(feat)
        if e.dim() == 2:                                  # shared queries (Q, D)
            hid = torch.matmul(e, W1)
        else:                                             # per-example queries (B, Q, D)
            hid = torch.bmm(e, W1)
        hid = F.relu(hid + b1[:, None, :])
        return torch.einsum("bqh,bh->bq", hid, w2) + b2


class ImplicitPDF(PoseDistributionModel):
    """``relu(A feat + B enc(R))`` followed by an MLP to one logit (Implicit-PDF's head)."""

    name = "implicitpdf"

    def __init__(self, *, mlp=(64, 64), **kw):
        super().__init__(**kw)
        mlp = tuple(int(m) for m in mlp)
        self.mlp_sizes = mlp
        self.vis = nn.Linear(self.backbone.out_dim, mlp[0])
        self.query = nn.Linear(enc_dim(self.n_freq), mlp[0])
        layers = []
        for a, b in zip(mlp[:-1], mlp[1:]):
            layers += [nn.Linear(a, b), nn.ReLU()]
        layers.append(nn.Linear(mlp[-1], 1))
        self.head = nn.Sequential(*layers)

    #: Grid logits this far (nats) below a box's best are -inf in :meth:`grid_logits` (pruned
    #: evaluation, :mod:`boatbench.baselines.pruned_grid`); ``None``: every rotation evaluated.
    prune_nats: float | None = pruned_grid.PRUNE_NATS

    def prepare(self, enc):
        return self.query(enc)                             # (Q, H) or (B, Q, H)

    def score(self, feat, q):
        v = self.vis(feat)[:, None, :]
        h = F.relu(v + (q[None] if q.dim() == 2 else q))
        return self.head(h)[..., 0]

    def grid_logits(self, feat, prepared, level):
        """As the base class, but (CPU inference, grids up to ``QUERY_CHUNK``) only the rotations within
        ``prune_nats`` of a box's best are evaluated, the others are -inf (same softmax up to
        ``N e^-prune_nats`` of the mass, :mod:`boatbench.baselines.pruned_grid`)."""
        if (self.prune_nats is None or torch.is_grad_enabled() or prepared.shape[0] > QUERY_CHUNK
                or prepared.device.type != "cpu"):
            return super().grid_logits(feat, prepared, level)
        return pruned_grid.pruned_logits(self.head, self.vis(feat), prepared, self.grid_groups(level, prepared),
                                         self.prune_nats)

    def grid_groups(self, level: int, prepared: torch.Tensor) -> pruned_grid.GridGroups:
        """The k-means groups of the level-``level`` grid's prepared queries, cached until the
        query layer's weights change."""
        key = (level, prepared.device, self.query.weight._version, self.query.bias._version,
               self.query.weight.data_ptr())
        cache = self.__dict__.setdefault("_groups_cache", {})
        if key not in cache:
            cache.clear()
            cache[key] = pruned_grid.group_grid(prepared)
        return cache[key]


MODEL_CLASSES = {"hyperposepdf": HyperPosePDF, "implicitpdf": ImplicitPDF}


def model_keys(method: str) -> tuple[str, ...]:
    """The settings the ``model`` section of a config may hold for ``method`` (constructor keywords)."""
    import inspect

    cls = MODEL_CLASSES[method]
    keys = []
    for c in (PoseDistributionModel, cls):
        keys += [p.name for p in inspect.signature(c.__init__).parameters.values()
                 if p.kind is p.KEYWORD_ONLY and p.name not in keys]
    return (*keys, "pretrained")


def build_model(method: str, model_config: dict, *, init_weights=None) -> PoseDistributionModel:
    """Model of ``method`` ("hyperposepdf" | "implicitpdf") from the ``model`` part of a config.

    ``model_config["pretrained"]`` (``null`` | ``"imagenet"`` | a weights file) is the initial
    backbone of a *training*; it is applied only when passed as ``init_weights`` (so that loading
    a checkpoint never fetches anything). Raises ValueError for an unknown method, an unknown key,
    a bad value, torchvision missing, or weights that cannot be read (the caller says where).
    """
    try:
        cls = MODEL_CLASSES[method]
    except KeyError:
        raise ValueError(f"unknown model {method!r}; expected one of {sorted(MODEL_CLASSES)}") from None
    unknown = [k for k in model_config if k not in model_keys(method)]
    if unknown:
        raise ValueError(f"unknown {method} model setting {unknown[0]!r}; expected one of "
                         f"{', '.join(model_keys(method))}")
    kwargs = {k: v for k, v in model_config.items() if k != "pretrained"}
    try:
        model = cls(**kwargs)
    except ImportError as exc:               # torchvision missing for a torchvision backbone
        raise ValueError(str(exc)) from None
    except (TypeError, ValueError) as exc:   # a value of the wrong type
        raise ValueError(f"bad {method} model setting: {exc}") from None
    if init_weights is not None:
        model.weights_source = load_backbone_weights(model.backbone, init_weights)
    return model


# --- rotation helpers ----------------------------------------------------------------------------

def project_to_so3(M: torch.Tensor) -> torch.Tensor:
    """Nearest rotation (Frobenius) to each (..., 3, 3) matrix, via SVD with a determinant fix."""
    U, _, Vh = torch.linalg.svd(M)
    d = torch.sign(torch.det(U @ Vh))
    D = torch.ones(*M.shape[:-2], 3, dtype=M.dtype, device=M.device)
    D[..., 2] = d
    return U @ torch.diag_embed(D) @ Vh


def _quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        torch.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        torch.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


# --- prediction ----------------------------------------------------------------------------------

@torch.no_grad()
def _marginal_matrix(level: int, yaw_bins: int) -> torch.Tensor:
    M = so3_grid.yaw_marginal_matrix(so3_grid.grid_yaw_deg(level), yaw_bins)
    return torch.from_numpy(M.astype(np.float32))


#: Crops per forward pass of :func:`predict`. A batch's last bits depend on its size and on each
#: crop's place in it, so every batch is padded to this size: a crop's prediction depends only on
#: the crops of its batch, and parts of a crop set split at multiples of it (:func:`batch_bounds`)
#: predict exactly what the whole set predicts.
PREDICT_BATCH = 64


def batch_bounds(n: int, parts: int, batch: int = PREDICT_BATCH) -> list[tuple[int, int]]:
    """Split ``range(n)`` into at most ``parts`` consecutive (start, stop) pieces at multiples of
    ``batch``, as even as whole batches allow (empty pieces left out): the pieces that worker
    processes may predict so that the result is byte-identical to one :func:`predict` call."""
    n_batches = -(-int(n) // batch)
    parts = max(1, min(int(parts), n_batches))
    cuts = [round(i * n_batches / parts) * batch for i in range(parts + 1)]
    return [(a, min(b, n)) for a, b in zip(cuts[:-1], cuts[1:]) if a < min(b, n)]


def predict(model: PoseDistributionModel, crops: np.ndarray, *, views: np.ndarray | None = None,
            yaw_bins: int = 72, batch: int = PREDICT_BATCH, level: int | None = None, refine_steps: int = 10,
            progress=None, workers: int | None = None) -> dict:
    """Run a model on uint8 crops (N, H, W, 3), bit-reproducibly (:func:`deterministic_inference`,
    1 thread; every batch padded to ``batch`` crops, see :data:`PREDICT_BATCH`).

    ``views`` (N, 3, 3): each crop's view ``W`` (:func:`boatbench.baselines.viewpoint.view_rotations`);
    the yaws are then camera-relative (``viewpoint.yaw_of``). Without views a crop is taken as
    seen along the optical axis and the yaw is the PASCAL3D+ azimuth of the rotation.

    ``workers``: threads that run batches side by side on the CPU (default :func:`predict_workers`);
    each batch is computed as by one thread alone (one intra-op thread, the same batch of
    ``batch`` crops), so the results do not depend on it, bit for bit.

    Returns numpy arrays: ``yaw_probs`` (N, yaw_bins) the yaw marginal of the grid distribution,
    ``yaw`` (N,) degrees, the yaw of the SO(3) mode (grid argmax refined by gradient ascent),
    ``rotation`` (N, 3, 3) that mode (boat -> ray camera).
    """
    from boatbench.baselines import viewpoint
    from boatbench.rotations import rotation_to_viewpoint

    model.eval()
    level = model.eval_level if level is None else int(level)
    device = model.device
    G = model.grid(level, device)
    n = crops.shape[0]
    if views is None:
        M = _marginal_matrix(level, yaw_bins)
    else:
        G64 = G.double().cpu().numpy()
        spacing = so3_grid.yaw_spacing_deg(so3_grid.grid_yaw_deg(level))
    probs_out = np.zeros((n, yaw_bins), np.float64)
    rot_out = np.zeros((n, 3, 3), np.float64)

    def one_batch(i: int) -> int:
        m = min(batch, n - i)
        block = np.ascontiguousarray(crops[i:i + batch])
        if m < batch:                         # pad with copies of the last crop, dropped below
            block = np.concatenate([block, np.repeat(block[-1:], batch - m, axis=0)])
        x = torch.from_numpy(block).to(device)
        with flushed_denormals():             # the flag is per thread
            p, feat = model.grid_probs(x, level)
            R0 = G[p.argmax(dim=1)]
            R = model.refine(feat, R0, steps=refine_steps) if refine_steps > 0 else R0
        p, R = p[:m], R[:m]
        if views is None:
            probs_out[i:i + batch] = (p.cpu() @ M).double().numpy()
        else:
            W = np.asarray(views[i:i + batch], dtype=np.float64)
            probs_out[i:i + batch] = so3_grid.yaw_histogram(p.double().cpu().numpy(), viewpoint.grid_yaws(G64, W),
                                                             yaw_bins, spacing)
        rot_out[i:i + batch] = R.double().cpu().numpy()
        return m

    starts = range(0, n, batch)
    workers = max(1, min(predict_workers(workers), len(starts))) if device.type == "cpu" else 1
    with deterministic_inference():
        if workers > 1 and isinstance(model, ImplicitPDF):     # its grid groups, once, before the threads
            with torch.no_grad():
                model.grid_groups(level, model.prepare(encode_rotations(G, model.n_freq)))
        if workers == 1:
            done = map(one_batch, starts)
        else:
            from concurrent.futures import ThreadPoolExecutor

            pool = ThreadPoolExecutor(workers, thread_name_prefix="predict")
            done = pool.map(one_batch, starts)
        try:
            for m in done:
                if progress is not None:
                    progress.update(m)
        finally:
            if workers > 1:
                pool.shutdown()
    probs_out /= probs_out.sum(axis=1, keepdims=True)
    if views is None:
        yaw, _, _ = rotation_to_viewpoint(rot_out)
    else:
        yaw = viewpoint.yaw_of(rot_out, np.asarray(views, dtype=np.float64))
    return {"yaw_probs": probs_out, "yaw": np.asarray(yaw, dtype=np.float64).reshape(n), "rotation": rot_out}
