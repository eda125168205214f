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

"""The inverse network (eq. 7) and what a robot needs beyond the paper.

g(x, x^alpha) = argmax_r cos(e(x^alpha), S_r e(x)) -- eq. 7 says argmin because the paper's
code minimised Keras' cosine *loss*. Beyond the paper: a sub-bin estimate from a parabola
through the peak and its two neighbours, a confidence (peak similarity and its margin over the
best shift away from the peak), and a flag when the best shift and the one R/2 away nearly tie
(the 180-degree ambiguity of symmetric objects).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .angles import fold_half_pi, shift_to_angle, wrap_pi
from .model import circular_similarity, placement_similarity

AMBIGUITY_MARGIN = 0.05  # a rival peak within this of the best one flags the estimate `ambiguous`


@dataclass
class InverseResult:
    """One entry per pair; all arrays have shape (b,)."""

    shift: np.ndarray  # integer argmax r of eq. 7
    shift_subbin: np.ndarray  # fractional shift from peak interpolation
    yaw: np.ndarray  # rotation from reference to current, radians in [-pi, pi)
    grasp: np.ndarray  # pi-folded grasp angle, radians in [-pi/2, pi/2)
    peak: np.ndarray  # cosine similarity at the peak, in [-1, 1]
    margin: np.ndarray  # peak minus the best similarity at least 2 bins away
    ambiguous: np.ndarray  # bool: peak and the shift R/2 away nearly tie
    similarity: np.ndarray  # (b, R) all cosine similarities
    confidence: np.ndarray  # posterior mass within `within_deg` of the estimate, in [0, 1]
    # bool: a view's latent fails the model's observability check (its confidence is then 0)
    unobservable: np.ndarray | None = None
    # (b, 2) with a placement search (3-D latents): the candidate placement of each view that won
    placement: np.ndarray | None = None
    # bool: the pair's answer is the second opinion's (Estimator second_opinion), not this model's
    second: np.ndarray | None = None

    def __len__(self):
        return len(self.shift)


def inverse_estimate(
    z_ref,
    z_cur,
    subbin: bool = True,
    ambiguity_margin: float = AMBIGUITY_MARGIN,
    temperature: float = 0.1,
    within_deg: float = 10.0,
    observable_min: float = 0.0,
    window: np.ndarray | None = None,
    window_bins: int = 0,
    agreement: np.ndarray | None = None,
    half_turn_agreement: np.ndarray | None = None,
) -> InverseResult:
    """Eq. 7 on batched latents (b, R) -> :class:`InverseResult` (torch or numpy inputs).

    Either side may instead hold each view's latents at K candidate placements of its polar grid,
    (b, K, R) with the model's own placement first (``placement_search``,
    :meth:`~.model.CentredPolarEncoder.placement_latents`): then eq. 7 is maximised over the shift
    *and* the two views' placements, r*, a*, b* = argmax cos(z_cur^b, S_r z_ref^a), and the estimate is
    read from that pair of placements' similarities (``placement`` says which won). Its confidence is
    still read from the own placements' similarities, at the chosen shift: the maximum over K x K
    curves is high for right and wrong answers alike, the unsearched curve is not.

    ``observable_min`` > 0: pairs in which either view's :func:`observability` is below it are marked
    ``unobservable`` and get confidence 0 (the estimate itself is eq. 7's, unchanged).

    ``window`` (b,) shifts: the argmax is taken only within ``window_bins`` of each (``verify_window``:
    the verified candidate's window, :func:`~.registration.verified_latents`), a refinement of eq. 7;
    the sub-bin step, margin, ambiguity and confidence read the whole curve at that shift.

    ``agreement`` (b,) in [0, 1] (``verify_agreement``: the two views' mask agreement at the verified
    placement, :func:`~.registration.mask_agreement`): the confidence is multiplied by it.
    ``half_turn_agreement`` (b,): the same masks' agreement with the estimate turned by half a turn; a
    pair whose silhouettes agree at least as well that way is flagged ``ambiguous`` (its answer may be
    half a turn off: the grasp angle is not)."""
    z_ref = torch.as_tensor(z_ref, dtype=torch.float32)
    z_cur = torch.as_tensor(z_cur, dtype=torch.float32)
    if z_ref.ndim == 1:
        z_ref = z_ref[None]
    if z_cur.ndim == 1:
        z_cur = z_cur[None]
    placement = None
    if z_ref.ndim == 3 or z_cur.ndim == 3:
        za = z_ref if z_ref.ndim == 3 else z_ref[:, None]
        zb = z_cur if z_cur.ndim == 3 else z_cur[:, None]
        b, kb = za.shape[0], zb.shape[1]
        sims = placement_similarity(za, zb)
        best = sims.amax(2).argmax(1)
        placement = np.stack([(best // kb).numpy(), (best % kb).numpy()], 1)
        sim = sims[torch.arange(b), best].numpy().astype(np.float64)
        own = sims[:, 0].numpy().astype(np.float64)
        z_ref, z_cur = za[:, 0], zb[:, 0]  # the own placements: observability
    else:
        sim = circular_similarity(z_ref, z_cur).numpy().astype(np.float64)
    res = estimate_from_similarity(
        sim,
        subbin=subbin,
        ambiguity_margin=ambiguity_margin,
        temperature=temperature,
        within_deg=within_deg,
        window=window,
        window_bins=window_bins,
        agreement=agreement,
        half_turn_agreement=half_turn_agreement,
    )
    if placement is not None:
        res.placement = placement
        res.confidence = posterior_mass(own, res.shift, temperature, within_deg)
    if observable_min > 0:
        worst = np.minimum(observability(z_ref, within_deg), observability(z_cur, within_deg))
        res.unobservable = ~(worst >= observable_min)  # a NaN fails too
        res.confidence = np.where(res.unobservable, 0.0, res.confidence)
    return res


def observability(z, within_deg: float = 10.0) -> np.ndarray:
    """How much a view's latent says about its own turn: the mean cosine similarity of the
    mean-centred latent with its own shifts by 1 .. w bins either way (w bins = ``within_deg``), (b, R)
    -> (b,).

    Why: the two views of a body of revolution are the same image, so eq. 7 finds them identical
    (peak 1 at shift 0, confidence near 1) whatever the turn, as it does for a real "no turn": the
    pair cannot tell. A model trained with such objects (``synth-scans --revolution``, shift targets
    that no latent can meet) gives them a latent with no smooth structure, whose similarity to its
    own small shifts is low, while a view that turns with the object keeps a smooth latent (high).
    A model not trained so does not separate them; its ``observable_min`` stays 0."""
    z = torch.as_tensor(z, dtype=torch.float32)
    if z.ndim == 1:
        z = z[None]
    R = z.shape[1]
    w = max(1, int(within_deg * R / 360.0))
    s = circular_similarity(z, z).numpy().astype(np.float64)
    lags = [r % R for k in range(1, w + 1) for r in (k, -k)]
    return s[:, lags].mean(1)


def bins_from(k, R: int) -> np.ndarray:
    """Circular distance in bins of each of the R shifts from each pair's shift k (b,): (b, R)."""
    return np.abs((np.arange(R)[None, :] - np.asarray(k).reshape(-1, 1) + R // 2) % R - R // 2)


def posterior_mass(sim: np.ndarray, k: np.ndarray, temperature: float = 0.1, within_deg: float = 10.0) -> np.ndarray:
    """Confidence: the mass of softmax(sim / temperature) within ``within_deg`` of the peak shift k.

    The shift-consistency loss trains exactly this softmax (a cross-entropy over the R shifts at the
    same temperature), so it reads as the probability that the estimate is within ``within_deg``; a
    180-degree rival or a flat similarity curve lowers it, as does a peak that is merely high.
    """
    _b, R = sim.shape
    logits = sim / temperature
    p = np.exp(logits - logits.max(1, keepdims=True))
    p /= p.sum(1, keepdims=True)
    d = bins_from(k, R) * 360.0 / R
    return (p * (d <= within_deg)).sum(1)


def estimate_from_similarity(
    sim: np.ndarray,
    subbin: bool = True,
    ambiguity_margin: float = AMBIGUITY_MARGIN,
    temperature: float = 0.1,
    within_deg: float = 10.0,
    window: np.ndarray | None = None,
    window_bins: int = 0,
    agreement: np.ndarray | None = None,
    half_turn_agreement: np.ndarray | None = None,
) -> InverseResult:
    """Eq. 7's readout of similarity curves (b, R); ``window``, ``window_bins``, ``agreement``,
    ``half_turn_agreement``: :func:`inverse_estimate`."""
    b, R = sim.shape
    rows = np.arange(b)
    if window is None:
        k = sim.argmax(axis=1)
    else:
        k = np.where(bins_from(window, R) <= window_bins, sim, -np.inf).argmax(axis=1)
    s0 = sim[rows, k]
    sm = sim[rows, (k - 1) % R]
    sp = sim[rows, (k + 1) % R]
    frac = np.zeros(b)
    if subbin:
        den = sm - 2.0 * s0 + sp
        ok = den < -1e-12
        frac[ok] = np.clip(0.5 * (sm[ok] - sp[ok]) / den[ok], -0.5, 0.5)
    d = bins_from(k, R)
    away = np.where(d >= 2, sim, -np.inf)
    runner_up = away.max(axis=1) if R > 4 else np.full(b, -1.0)
    opp = np.stack([sim[rows, (k + R // 2 + j) % R] for j in (-1, 0, 1)], 1).max(1)
    r_hat = k + frac
    yaw = wrap_pi(shift_to_angle(r_hat, R))
    return InverseResult(
        shift=k,
        shift_subbin=r_hat % R,
        yaw=yaw,
        grasp=fold_half_pi(yaw),
        peak=s0,
        margin=s0 - runner_up,
        ambiguous=((s0 - opp) < ambiguity_margin)
        | (
            np.zeros(b, bool)
            if agreement is None or half_turn_agreement is None
            else np.asarray(half_turn_agreement) >= np.asarray(agreement)
        ),
        similarity=sim,
        confidence=posterior_mass(sim, k, temperature, within_deg)
        * (1.0 if agreement is None else np.clip(np.asarray(agreement, np.float64), 0.0, 1.0)),
        unobservable=np.zeros(b, bool),
    )
