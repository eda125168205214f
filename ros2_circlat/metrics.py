# Copyright 2026 ros2_circlat maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""The scores every tool reports, in one place: the paper's E_2pi and E_pi (eqs. 8, 9), the
robotics-facing summary beside them (median error, share within 5/10/15 degrees, half-turn flips), and
how well a confidence ranks the answers (AUROC, the errors of the most confident share)."""

from __future__ import annotations

import math

import numpy as np

from .angles import wrap_pi


def e_2pi(alpha, alpha_hat) -> np.ndarray:
    """Eq. 8: E_2pi = (atan2(sin(a - a^), cos(a - a^)) / pi)^2; 1 at a 180-degree error."""
    d = np.asarray(alpha, dtype=np.float64) - np.asarray(alpha_hat, dtype=np.float64)
    return (np.arctan2(np.sin(d), np.cos(d)) / math.pi) ** 2


def e_pi(alpha, alpha_hat) -> np.ndarray:
    """Eq. 9: E_pi = sin^2(a - a^); blind to 180-degree flips, 1 at 90 degrees."""
    d = np.asarray(alpha, dtype=np.float64) - np.asarray(alpha_hat, dtype=np.float64)
    return np.sin(d) ** 2


def angle_error_summary(alpha, alpha_hat, ambiguous=None) -> dict[str, float]:
    """E_2pi, E_pi (means) and the robotics-facing numbers beyond the paper.

    ``flip_rate`` is the share of estimates closer to the truth plus pi than to the truth
    (a 180-degree confusion, harmless for a two-finger grasp). With ``ambiguous`` (each estimate's
    half-turn flag) also ``unflagged_flips``: how many of those flips were not flagged.
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    alpha_hat = np.asarray(alpha_hat, dtype=np.float64)
    err = np.abs(wrap_pi(alpha_hat - alpha))
    deg = np.degrees(err)
    n = int(err.size)
    if n == 0:
        nan = float("nan")
        return {
            "n": 0,
            "E_2pi": nan,
            "E_pi": nan,
            "median_deg": nan,
            "within_5": nan,
            "within_10": nan,
            "within_15": nan,
            "flip_rate": nan,
        }
    return {
        "n": n,
        "E_2pi": float(e_2pi(alpha, alpha_hat).mean()),
        "E_pi": float(e_pi(alpha, alpha_hat).mean()),
        "median_deg": float(np.median(deg)),
        "within_5": float((deg <= 5.0).mean()),
        "within_10": float((deg <= 10.0).mean()),
        "within_15": float((deg <= 15.0).mean()),
        "flip_rate": float((err > math.pi / 2).mean()),
        **(
            {}
            if ambiguous is None
            else {"unflagged_flips": int(((err > math.pi / 2) & ~np.asarray(ambiguous, bool)).sum())}
        ),
    }


def auroc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve (Mann-Whitney U with ties counted half)."""
    pos, neg = score[positive], score[~positive]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    order = np.argsort(np.concatenate([pos, neg]), kind="mergesort")
    ranks = np.empty(len(order))
    allv = np.concatenate([pos, neg])[order]
    r = np.arange(1, len(order) + 1, dtype=np.float64)
    # average ranks over ties
    _, inv, counts = np.unique(allv, return_inverse=True, return_counts=True)
    sums = np.bincount(inv, weights=r)
    ranks[order] = (sums / counts)[inv]
    return float((ranks[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def coverage_errors(alpha, yaw, conf, keep: float) -> dict:
    k = max(1, int(round(keep * len(conf))))
    idx = np.argsort(-conf)[:k]
    return angle_error_summary(alpha[idx], yaw[idx])


def confidence_summary(alpha, yaw, confidence, peak, within_deg: float = 10.0, threshold: float | None = None) -> dict:
    """How well a published confidence ranks the estimates ``yaw`` of the true turns ``alpha`` (radians,
    (n,)): its AUROC for the yaw within ``within_deg`` (``auroc_within_10``), the same for the grasp angle
    (pi-folded: an estimate off by 180 degrees is a right grasp; ``auroc_grasp_within_10``), the peak
    cosine's AUROC for the yaw, the errors of the most confident 90 % and 50 % of the pairs; and risk
    and coverage at ``threshold`` (the node's default ``confidence_threshold``): the share answered,
    the share of those whose grasp is within ``within_deg`` (``right_answered``), and the expected
    calibration error of the confidence for that grasp (``ece_grasp``)."""
    if threshold is None:  # the node's default
        from .params import BY_NAME

        threshold = float(BY_NAME["confidence_threshold"].default)  # type: ignore[arg-type]
    deg = np.degrees(np.abs(wrap_pi(np.asarray(yaw) - np.asarray(alpha))))
    grasp_ok = np.minimum(deg, 180 - deg) <= within_deg
    conf = np.asarray(confidence, np.float64)
    kept = conf >= threshold
    return {
        "auroc_within_10": auroc(confidence, deg <= within_deg),
        "auroc_grasp_within_10": auroc(confidence, grasp_ok),
        "auroc_peak_within_10": auroc(peak, deg <= within_deg),
        "keep_90": coverage_errors(alpha, yaw, confidence, 0.9),
        "keep_50": coverage_errors(alpha, yaw, confidence, 0.5),
        "threshold": threshold,
        "answered": float(kept.mean()) if len(kept) else float("nan"),
        "right_answered": float(grasp_ok[kept].mean()) if kept.any() else float("nan"),
        "ece_grasp": expected_calibration_error(conf, grasp_ok) if len(conf) else float("nan"),
    }


# --------------------------------------------------------------------------- calibration
def logit(p) -> np.ndarray:
    p = np.clip(np.asarray(p, np.float64), 1e-4, 1 - 1e-4)
    return np.log(p / (1 - p))


def platt(score, positive, l2: float = 0.1) -> tuple[float, float]:
    """Platt scaling on the logit of a confidence in [0, 1]: (a, b) of P(positive) = sigmoid(a logit(score)
    + b), by damped Newton steps on the log-loss with ``l2`` pulling (a, b) toward the identity (1, 0),
    which keeps a nearly separable set (few failures, all at a raw confidence near 0) finite."""
    x = logit(score)
    y = np.asarray(positive, np.float64)
    X = np.stack([x, np.ones_like(x)], 1)
    w0 = np.array([1.0, 0.0])

    def loss(w):
        z = np.clip(X @ w, -30, 30)
        return float(np.sum(np.logaddexp(0.0, z) - y * z) + 0.5 * l2 * np.sum((w - w0) ** 2))

    w = w0.copy()
    for _ in range(200):
        p = 1.0 / (1.0 + np.exp(-np.clip(X @ w, -30, 30)))
        g = X.T @ (p - y) + l2 * (w - w0)
        H = (X * (p * (1 - p))[:, None]).T @ X + l2 * np.eye(2)
        step = np.linalg.solve(H, g)
        t, now = 1.0, loss(w)
        while loss(w - t * step) > now and t > 1e-4:  # halve the step until the loss falls
            t /= 2
        w = w - t * step
        if np.abs(t * step).max() < 1e-9:
            break
    return float(w[0]), float(w[1])


def platt_apply(score, a: float, b: float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(a * logit(score) + b, -30, 30)))


def reliability(confidence, positive, bins: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per confidence bin of width 1/bins: (mean confidence, share of positives, count); NaN where empty."""
    c = np.clip(np.asarray(confidence, np.float64), 0.0, 1.0)
    ok = np.asarray(positive, np.float64)
    idx = np.minimum((c * bins).astype(int), bins - 1)
    n = np.bincount(idx, minlength=bins).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_c = np.bincount(idx, weights=c, minlength=bins) / n
        share = np.bincount(idx, weights=ok, minlength=bins) / n
    return mean_c, share, n


def expected_calibration_error(confidence, positive, bins: int = 10) -> float:
    """ECE: the count-weighted mean |share of positives - mean confidence| over :func:`reliability` bins."""
    mean_c, share, n = reliability(confidence, positive, bins)
    used = n > 0
    return float((np.abs(share[used] - mean_c[used]) * n[used]).sum() / max(1.0, n.sum()))
