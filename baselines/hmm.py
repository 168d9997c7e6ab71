"""A hidden Markov model over yaw bins along a track: forward filter and forward-backward smoother.

States are the ``B`` yaw bins of the single-image distributions (bin i centred at ``i * 360 / B``
degrees). Per frame ``t`` of one track segment:

* **emission** ``e_t = (1 - floor) * normalise(p_t ** temperature) + floor / B``, where ``p_t`` is
  the single-image yaw distribution: tempered (``temperature`` < 1) because consecutive frames of
  one boat are far from independent evidence, and floored so that one confident wrong image cannot
  rule a hypothesis out;
* **transition** between frames one apart: the yaw changes by ``d`` with the bin mass of a mixture
  of wrapped normals: ``(1 - turn_prob - flip_prob) N(0, drift_deg)`` (heading drift),
  ``turn_prob N(0, turn_deg)`` (turns) and ``flip_prob N(180, drift_deg)`` (a rare 180-degree change,
  which lets a track that started on the wrong side of a near-symmetric hull switch over);
  ``g`` frames apart (a gap inside a segment, at most ``max_gap``): the ``g``-fold circular
  convolution of that kernel.

``hmm_filter`` returns the causal posteriors ``P(yaw_t | images_0..t)``; ``hmm_smoother`` the
offline ``P(yaw_t | all images of the segment)``. Both start from a uniform prior. Reported yaw
(:func:`decide`): the single image's own yaw where the posterior gives the 60 degrees around it
(within acc30's 30 degrees) at least ``switch_mass`` of its mass, else the posterior's mode refined
below the bin width (``boatbench.angles.distribution_mode_deg``): with ``switch_mass`` < 1 the model
overrules an image only when it all but rules it out, so that it breaks few boxes the image had
right, and keeps the refined single-image estimate where it agrees.

``hmm-smoother-trajectory`` and ``hmm-filter-trajectory`` are the same model with one more factor in
each emission: ``exp`` of the heading log-weights of the box's motion on the sea plane
(:func:`boatbench.baselines.trajectory.heading_log_weights`; ``evidence_*`` parameters), put in
through :func:`with_evidence`.

``fit_motion`` fits ``drift_deg``, ``turn_prob`` and ``turn_deg`` by maximum likelihood to the
ground-truth yaw changes of consecutive labelled frames; a scale of both standard deviations, the
emission parameters, ``flip_prob`` and ``switch_mass`` are chosen by a grid on val
(``scripts/fit_temporal.py``). Numpy only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from boatbench.angles import bin_centers_deg, distribution_mode_deg, wrap_deg, yaw_error_deg


@dataclass(frozen=True)
class HMMParams:
    """Parameters of the yaw HMM (defaults: a generic prior, used where no fitted file exists)."""

    drift_deg: float = 2.0        # std of the per-frame yaw change outside turns, degrees
    turn_prob: float = 0.05       # share of frame steps in a turn
    turn_deg: float = 10.0        # std of the per-frame yaw change in a turn, degrees
    flip_prob: float = 0.001      # probability of a 180-degree change per frame step
    temperature: float = 0.5      # emission = single-image distribution ** temperature (normalised)
    floor: float = 0.01           # weight of the uniform distribution mixed into each emission
    switch_mass: float = 1.0      # report the posterior's mode only where it gives the single-image yaw less mass
    # heading evidence from the track's motion on the sea plane (hmm-*-trajectory only; 0 = none):
    evidence_lateral: float = 0.0  # log-weight of the motion across the line of sight (trajectory.heading_log_weights)
    evidence_radial: float = 0.0   # log-weight of the motion along the line of sight
    evidence_speed: float = 1.0    # m/s at which a motion component reaches its full weight

    def as_dict(self) -> dict:
        return {k: float(v) for k, v in asdict(self).items()}


def _wrapped_normal_bins(mean_deg: float, std_deg: float, bins: int) -> np.ndarray:
    """Mass of a wrapped normal ``N(mean, std)`` in each bin of width ``360 / bins`` centred at ``i * width``."""
    from scipy.special import ndtr

    w = 360.0 / bins
    edges = (np.arange(bins + 1) - 0.5) * w - mean_deg
    std = max(float(std_deg), 1e-6)
    mass = np.zeros(bins)
    for k in range(-3, 4):                      # wraps; enough for std up to ~ 180 degrees
        c = ndtr((edges + 360.0 * k) / std)
        mass += np.diff(c)
    return mass / mass.sum()


def step_kernel(params: HMMParams, bins: int) -> np.ndarray:
    """P(yaw bin changes by d bins) over one frame step, d = 0 .. bins - 1 (circular), sums to 1."""
    stay = 1.0 - params.turn_prob - params.flip_prob
    if stay < 0:
        raise ValueError("turn_prob + flip_prob must be at most 1")
    return (stay * _wrapped_normal_bins(0.0, params.drift_deg, bins)
            + params.turn_prob * _wrapped_normal_bins(0.0, params.turn_deg, bins)
            + params.flip_prob * _wrapped_normal_bins(180.0, params.drift_deg, bins))


@lru_cache(maxsize=64)
def _transition(params: HMMParams, bins: int, gap: int) -> np.ndarray:
    """Circulant (bins, bins) matrix ``T[i, j] = P(bin i at t + gap | bin j at t)``: the kernel convolved ``gap`` times."""
    k = step_kernel(params, bins)
    kg = np.fft.irfft(np.fft.rfft(k) ** int(gap), n=bins)
    kg = np.clip(kg, 0.0, None)
    kg /= kg.sum()
    idx = (np.arange(bins)[:, None] - np.arange(bins)[None, :]) % bins
    return kg[idx]


def emissions(probs: np.ndarray, params: HMMParams) -> np.ndarray:
    """(T, B) single-image distributions -> (T, B) emission weights (rows sum to 1)."""
    q = _normalised_exp(params.temperature * _log(probs))
    return (1.0 - params.floor) * q + params.floor / q.shape[1]


def _log(probs) -> np.ndarray:
    return np.log(np.clip(np.asarray(probs, dtype=np.float64), 1e-300, None))


def _normalised_exp(lg: np.ndarray) -> np.ndarray:
    """Rows of ``exp(lg)`` scaled to sum to 1 (computed without overflow)."""
    q = np.exp(lg - lg.max(axis=1, keepdims=True))
    return q / q.sum(axis=1, keepdims=True)


def with_evidence(probs: np.ndarray, log_weights: np.ndarray, params: HMMParams) -> np.ndarray:
    """(T, B) distributions whose tempered emission (:func:`emissions`) is the tempered single-image
    distribution times ``exp(log_weights)``: ``p * exp(log_weights / temperature)``, normalised; how the
    ``hmm-*-trajectory`` methods add the sea-plane motion's heading evidence to the images."""
    return _normalised_exp(_log(probs) + np.asarray(log_weights) / params.temperature)


def _forward(e: np.ndarray, gaps: np.ndarray, params: HMMParams) -> np.ndarray:
    T, B = e.shape
    alpha = np.empty_like(e)
    a = e[0] / e[0].sum()
    alpha[0] = a
    for t in range(1, T):
        a = e[t] * (_transition(params, B, int(gaps[t - 1])) @ a)
        a /= a.sum()
        alpha[t] = a
    return alpha


def _gaps(frames, T: int) -> np.ndarray:
    if frames is None:
        return np.ones(max(T - 1, 0), dtype=np.int64)
    g = np.diff(np.asarray(frames, dtype=np.int64))
    if (g <= 0).any():
        raise ValueError("frames of a track segment must be strictly increasing")
    return g


def hmm_filter(probs: np.ndarray, params: HMMParams = HMMParams(), frames=None):
    """Causal posteriors of one track segment: (T, B) distributions -> (posteriors (T, B), modes (T,) degrees).

    ``frames`` (T,): frame numbers (a step of g frames uses the g-step transition); default consecutive.
    """

    e = emissions(probs, params)
    alpha = _forward(e, _gaps(frames, len(e)), params)
    return alpha, distribution_mode_deg(alpha)


def hmm_smoother(probs: np.ndarray, params: HMMParams = HMMParams(), frames=None):
    """Offline posteriors (forward-backward) of one track segment: -> (posteriors (T, B), modes (T,) degrees)."""

    e = emissions(probs, params)
    T, B = e.shape
    gaps = _gaps(frames, T)
    alpha = _forward(e, gaps, params)
    post = np.empty_like(e)
    b = np.ones(B) / B
    post[-1] = alpha[-1]
    for t in range(T - 2, -1, -1):
        b = _transition(params, B, int(gaps[t])).T @ (e[t + 1] * b)
        b /= b.sum()
        g = alpha[t] * b
        post[t] = g / g.sum()
    return post, distribution_mode_deg(post)


def mass_near(post: np.ndarray, yaw_deg: np.ndarray, within_deg: float = 30.0) -> np.ndarray:
    """Posterior mass (T,) of the bins whose centres lie within ``within_deg`` of ``yaw_deg`` (T,)."""
    d = yaw_error_deg(bin_centers_deg(post.shape[1])[None, :], np.asarray(yaw_deg, dtype=np.float64)[:, None])
    return (post * (d <= within_deg)).sum(axis=1)


def decide(post: np.ndarray, single_yaw_deg: np.ndarray, params: HMMParams) -> np.ndarray:
    """Reported yaw (T,) degrees: the single image's where the posterior leaves it at least
    ``switch_mass`` of its mass within 30 degrees, else the posterior's refined mode."""

    single = np.asarray(single_yaw_deg, dtype=np.float64)
    keep = mass_near(post, single) >= params.switch_mass
    return np.where(keep, single, distribution_mode_deg(post))


# --- fitting ------------------------------------------------------------------------------------

def motion_log_likelihood(steps_deg: np.ndarray, drift_deg: float, turn_prob: float, turn_deg: float) -> float:
    """Log-likelihood (nats) of one-frame yaw changes (degrees, wrapped to [-180, 180)) under the
    drift/turn mixture of wrapped normals (the flip component left out: ground truth never flips)."""
    d = np.asarray(wrap_deg(np.asarray(steps_deg, dtype=np.float64) + 180.0) - 180.0)

    def wn(std):
        s = np.zeros_like(d)
        for k in range(-3, 4):
            s += np.exp(-0.5 * ((d + 360.0 * k) / std) ** 2)
        return s / (std * np.sqrt(2.0 * np.pi))

    dens = (1.0 - turn_prob) * wn(drift_deg) + turn_prob * wn(turn_deg)
    return float(np.log(np.maximum(dens, 1e-300)).sum())


def fit_motion(steps_deg: np.ndarray) -> dict:
    """Maximum-likelihood ``drift_deg``, ``turn_prob``, ``turn_deg`` of one-frame ground-truth yaw
    changes (degrees): Nelder-Mead over (log drift, logit turn_prob, log(turn - drift)), so that
    ``turn_deg > drift_deg``. Returns the three and ``log_likelihood``, ``steps`` (the count)."""
    from scipy.optimize import minimize

    d = np.asarray(steps_deg, dtype=np.float64)
    if d.size < 10:
        raise ValueError(f"need at least 10 yaw changes to fit the motion, got {d.size}")

    def unpack(x):
        drift = float(np.exp(x[0]))
        return drift, float(1.0 / (1.0 + np.exp(-x[1]))), drift + float(np.exp(x[2]))

    def nll(x):
        return -motion_log_likelihood(d, *unpack(x))

    spread = float(np.std(wrap_deg(d + 180.0) - 180.0)) or 1.0
    res = minimize(nll, np.array([np.log(max(spread / 2, 0.05)), -3.0, np.log(spread * 2)]), method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 4000})
    drift, turn_prob, turn = unpack(res.x)
    return {"drift_deg": drift, "turn_prob": turn_prob, "turn_deg": turn,
            "log_likelihood": -float(res.fun), "steps": int(d.size)}


# --- fitted parameters on disk ------------------------------------------------------------------

#: ``baselines/checkpoints/temporal-<model>-<dataset>.json``: fitted by ``scripts/fit_temporal.py``.
FITTED_FORMAT = "boatbench-temporal/1"


def fitted_path(model: str, dataset: str):
    from boatbench.baselines.checkpoint import CHECKPOINT_DIR

    return CHECKPOINT_DIR / f"temporal-{model}-{dataset}.json"


#: Which of a fitted file's two choices a run uses: the most accurate grid point, or the most
#: accurate one among those that break few boxes the single image has right (``bounded``).
CHOICES = ("accurate", "bounded")


def load_fitted(model: str, dataset: str, method: str, choice: str = "accurate") -> tuple[HMMParams, str]:
    """The fitted parameters of ``method`` (an ``hmm-*`` method) for the single-image ``model`` on
    ``dataset`` (else on the synthetic dataset of its platform), and where they come from;
    :class:`HMMParams`'s defaults when no file holds them. ``choice`` (:data:`CHOICES`): the file's
    most accurate point, or its ``bounded`` one (a file without it: the most accurate, and the
    source says so)."""
    import json

    from boatbench.dataset.registry import spec

    try:
        platform = spec(dataset).platform
    except Exception:                         # noqa: BLE001 - an unregistered dataset: no fallback
        platform = None
    candidates = [dataset] + ([f"synth-{platform}"] if platform in ("uav", "usv") else [])
    for ds in candidates:
        p = fitted_path(model, ds)
        if p.exists():
            rec = json.loads(p.read_text())
            if rec.get("format") == FITTED_FORMAT and method in rec.get("methods", {}):
                split = rec.get("fitted_on", {}).get("split", "train")
                fitted = rec["methods"][method]
                source = f"fitted on {ds} {split}, generator {rec.get('generator', '?')} ({p.name})"
                if choice == "bounded":
                    if "bounded" not in fitted:
                        return HMMParams(**fitted["params"]), source + "; no bounded choice in the file: the most accurate"
                    b = fitted["bounded"]
                    return (HMMParams(**b["params"]),
                            source + f"; the most accurate point breaking at most {b['max_broken']:g} % of the "
                                     "single image's right boxes")
                return HMMParams(**fitted["params"]), source
    return HMMParams(), "default parameters (no fitted file)"
