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

"""Beyond the paper: eq. 7's candidate angles checked by registering the two views (centred preset).

Why (docs/experiments.md, "Not the mask's shape but the grid's placement"): given each view's own mask and
the *true* grid placement the shipped model is nearly exact; its error on clutter is the two views'
grid centres landing on different points of the object, because each view's mask errs on its own. The
pair itself fixes that: rotated by the right angle, the current view's masked image lies on the
reference's once its grid sits on the point that corresponds to the reference's grid centre.

:func:`verified_latents`, for a pair (a = reference, b = current):

1. eq. 7's similarity curve of the one-pass latents proposes the ``k`` highest peaks
   (:func:`candidate_shifts`, at least 12 degrees apart) as candidate angles;
2. for each candidate angle, :func:`register` moves view b's grid centre (by up to 8 px of the 64 px
   input in 4 px steps, then by up to 2 px in 1 px steps about the best) and scales its radius
   (0.9-1.1, then 0.95-1.05) to maximise the cosine between view
   a's features (its masked, normalised image and its mask, at half the input's resolution) and view
   b's, turned back by that angle about b's centre onto a's (:func:`warp_onto`);
3. view b's latent is computed again with its grid where each candidate's registration put it, and
   eq. 7's plain-cosine peak within 12 degrees of the candidate read from it; the candidate with the
   highest registration cosine + that peak wins (the images' and the latents' votes: the cosine alone
   leaves about twice the error, docs/experiments.md), and eq. 7 (:func:`~.inverse.inverse_estimate`)
   reads the angle from the reference's latent and the winner's, as always.

No training is involved; the latents, the polar stack and eq. 7 are the model's own.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from .angles import TWO_PI
from .model import CentredPolarEncoder, circular_similarity

# the two rounds of the search: centre offsets in px of the features registered (verified_latents
# registers at half the model's input resolution: there one is two px of the input), radius factors
COARSE = ((-4.0, -2.0, 0.0, 2.0, 4.0), (0.9, 1.0, 1.1))
FINE = ((-1.0, -0.5, 0.0, 0.5, 1.0), (0.95, 1.0, 1.05))


def candidate_shifts(sim: torch.Tensor, k: int, separation: int) -> torch.Tensor:
    """The ``k`` highest peaks of each circular similarity curve (b, R), greedily, each at least
    ``separation`` + 1 bins (circularly) from the ones before: (b, k) shift indices, highest first."""
    s = sim.clone()
    R = s.shape[1]
    idx = torch.arange(R, device=s.device)
    out = []
    for _ in range(k):
        j = s.argmax(1)
        out.append(j)
        d = (idx[None] - j[:, None]) % R
        s[torch.minimum(d, R - d) <= separation] = -math.inf
    return torch.stack(out, 1)


def warp_onto(
    feat_b: torch.Tensor, centre_a: torch.Tensor, centre_b: torch.Tensor, scale: torch.Tensor, angle: torch.Tensor
) -> torch.Tensor:
    """View b's features (n, c, h, w) seen in view a's frame, for m candidate placements each:
    out[i, j](u) = feat_b[i](centre_b[i, j] + scale[i, j] * Rot(angle[i]) (u - centre_a[i])), u in
    grid_sample units (x right, y down, [-1, 1] at the frame's edges) and Rot(t) = [[cos t, sin t],
    [-sin t, cos t]] on (x, y), the counter-clockwise turn by t on the display (y points down): if b
    shows a turned counter-clockwise by t about the point that a shows at ``centre_a`` and b at
    ``centre_b``, and enlarged ``scale`` times, out is a. centre_b (n, m, 2), scale (n, m), angle (n,)
    -> (n, m, c, h, w); zeros outside b's frame."""
    n, c, h, w = feat_b.shape
    m = centre_b.shape[1]
    ys = (2 * torch.arange(h, dtype=feat_b.dtype, device=feat_b.device) + 1) / h - 1
    xs = (2 * torch.arange(w, dtype=feat_b.dtype, device=feat_b.device) + 1) / w - 1
    dx = xs[None, None, :] - centre_a[:, 0, None, None]  # (n, 1, w)
    dy = ys[None, :, None] - centre_a[:, 1, None, None]  # (n, h, 1)
    co, si = torch.cos(angle)[:, None, None], torch.sin(angle)[:, None, None]
    rx = co * dx + si * dy  # (n, h, w)
    ry = co * dy - si * dx
    rot = torch.stack([rx, ry], -1)  # (n, h, w, 2)
    grid = centre_b[:, :, None, None, :] + scale[:, :, None, None, None] * rot[:, None]  # (n, m, h, w, 2)
    # the m placements stacked along the output's height: one sampling of each source, no copies of it
    out = F.grid_sample(
        feat_b, grid.reshape(n, m * h, w, 2), mode="bilinear", padding_mode="zeros", align_corners=False
    )
    return out.view(n, c, m, h, w).transpose(1, 2)


def _cosine(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Cosine of (n, 1, ...) and (n, m, ...) over everything after m -> (n, m)."""
    dims = tuple(range(2, a.ndim))
    return (a * b).sum(dims) / (a.pow(2).sum(dims).sqrt() * b.pow(2).sum(dims).sqrt() + 1e-6)


def register(
    feat_a: torch.Tensor,
    feat_b: torch.Tensor,
    centre_a: torch.Tensor,
    centre_b: torch.Tensor,
    scale: torch.Tensor,
    angle: torch.Tensor,
    rounds: tuple = (COARSE, FINE),
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The placement of view b's grid (centre (n, 2), radius factor relative to a's (n,)) that best lays
    b's features, turned back by ``angle`` (n, counter-clockwise: :func:`warp_onto`), onto a's, and its
    cosine (n,): an exhaustive search over the centre offsets (px of these features) x offsets x
    factors of each round (:data:`COARSE`, then :data:`FINE` about the coarse winner), from
    ``centre_b`` and ``scale`` (n,)."""
    n, _, h, _ = feat_a.shape
    best = feat_a.new_empty(0)
    for offsets, factors in rounds:
        off = torch.tensor([(dx, dy) for dx in offsets for dy in offsets for _ in factors], dtype=feat_a.dtype)
        fac = torch.tensor([f for _ in offsets for _ in offsets for f in factors], dtype=feat_a.dtype)
        cands_c = centre_b[:, None, :] + off[None].to(feat_a.device) * (2.0 / h)  # (n, m, 2)
        cands_s = scale[:, None] * fac[None].to(feat_a.device)  # (n, m)
        score = _cosine(feat_a[:, None], warp_onto(feat_b, centre_a, cands_c, cands_s, angle))
        best, j = score.max(1)
        ar = torch.arange(n, device=feat_a.device)
        centre_b, scale = cands_c[ar, j], cands_s[ar, j]
    return centre_b, scale, best


def window_bins(R: int) -> int:
    """Half-width in bins of a candidate's window (12 degrees): how far apart candidates are, where
    a candidate's eq. 7 peak is read, and ``verify_window``'s readout (:func:`~.inverse.inverse_estimate`)."""
    return max(1, round(R / 30))


def fourier_mellin_shifts(f_a: torch.Tensor, f_b: torch.Tensor, R: int) -> torch.Tensor:
    """``verify_fourier_mellin``'s candidates: the Fourier-Mellin angle
    (:func:`~.classical.fourier_mellin`: the FFT magnitude ignores where the object sits) between
    each pair's masked, normalised views (the channel mean of :meth:`~.model.CentredPolarEncoder._features`
    without the mask: the background is already zero), and that angle turned by 180 degrees, as shifts
    of the R-bin circle: (n, c + 1, h, w) x 2 -> (n, 2). Why: the pairs whose right angle is not among
    eq. 7's highest peaks are about half of the verified estimates' errors beyond 10 degrees
    (docs/experiments.md); the masked Fourier-Mellin angle is right for some of them."""
    from .classical import fourier_mellin

    ga, gb = f_a[:, :-1].mean(1).cpu().numpy(), f_b[:, :-1].mean(1).cpu().numpy()
    angles = torch.tensor([fourier_mellin(a, b) for a, b in zip(ga, gb)], dtype=torch.float64)
    s = torch.round(angles / (TWO_PI / R)).long() % R  # counter-clockwise angle -> shift (shift_to_angle's inverse)
    return torch.stack([s, (s + R // 2) % R], 1).to(f_a.device)


def window_peak(sim: torch.Tensor, inwin: torch.Tensor) -> torch.Tensor:
    """Each candidate's eq. 7 peak within its window: similarity curves (n, m, R) and the window's
    bins (n, m, R) bool -> (n, m)."""
    return torch.where(inwin, sim, torch.full_like(sim, -math.inf)).amax(2)


def _laid_on(pf_b: torch.Tensor, centre_a, centre_b, scale, angle) -> torch.Tensor:
    """View b's mask (n, 1, h, w) laid on view a by one placement per pair (:func:`warp_onto`)."""
    return warp_onto(pf_b, centre_a, centre_b[:, None], scale[:, None], angle)[:, 0]


def mask_agreement(
    pf_a: torch.Tensor, pf_b: torch.Tensor, centre_a: torch.Tensor, centre_b: torch.Tensor, scale, angle
) -> torch.Tensor:
    """``verify_agreement``: how well the two views' masks (n, 1, h, w) agree once the estimated turn is
    undone, the soft IoU sum(min(a, b')) / sum(max(a, b')) of view a's mask and view b's laid on it by the
    placement (:func:`warp_onto`): (n,) in [0, 1]. Why: the estimate rests on both masks; where one took
    a piece of background, or the angle is wrong, they do not coincide (docs/experiments.md, "The two masks
    agree")."""
    on_a = _laid_on(pf_b, centre_a, centre_b, scale, angle)
    return torch.minimum(pf_a, on_a).sum((1, 2, 3)) / torch.maximum(pf_a, on_a).sum((1, 2, 3)).clamp_min(1e-6)


@torch.no_grad()
def verified_latents(
    encoder: CentredPolarEncoder,
    x_a: torch.Tensor,
    x_b: torch.Tensor,
    k: int,
    fourier_mellin: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, dict]:
    """Normalised input images of the reference views x_a and the current views x_b (n, c, h, w) ->
    (z_a, z_b', info): the reference's one-pass latent and the current view's latent with its grid
    where the registration of the best-verified candidate put it (module docstring), both (n, R), for
    :func:`~.inverse.inverse_estimate`. ``fourier_mellin``: two more candidates per pair
    (:func:`fourier_mellin_shifts`). ``info``: ``candidates`` (n, m) shifts, ``scores`` (n, m)
    registration cosines, ``peaks`` (n, m) eq. 7's peak within the candidate's window after the
    re-placement, ``chosen`` (n,) the winning candidate's index (highest score + peak) and ``window``
    (n,) its shift (``verify_window`` reads eq. 7 within :func:`window_bins` of it).
    The estimate is read from the reference's latent and the winner's re-placed one.
    ``info["similarities"]`` (n, m, R): eq. 7's plain-cosine curves of the reference's latent and each
    candidate's re-placed one.
    ``info["agreement"]`` (n,): the two masks' :func:`mask_agreement` at the winner's placement.
    ``info["centres"]`` (n, m, 2) and ``info["scales"]`` (n, m): each candidate's registered placement of
    view b (:func:`register`: centre in grid units, radius factor relative to view a's)."""
    R = encoder.cfg.R
    sep = window_bins(R)  # candidates at least 12 degrees apart; the peak read within +-sep
    n = x_a.shape[0]
    x = torch.cat([x_a, x_b])  # both views in one batch (every step is per image)
    pf, c, r = encoder.inference_placement(x)
    f = encoder._features(x, pf)
    z = encoder._polar_stack(f, c, r)
    (f_a, f_b), (c_a, c_b), (r_a, r_b), (z_a, z_b) = (v.split(n) for v in (f, c, r, z))
    cand = candidate_shifts(circular_similarity(z_a, z_b, centre=False), min(k, R), sep)
    if fourier_mellin:
        cand = torch.cat([cand, fourier_mellin_shifts(f_a, f_b, R)], 1)
    m = cand.shape[1]
    # registered at half the input's resolution (the mask head's own): a quarter of the work; every
    # candidate of every pair in one batch, row i * m + j = pair i's candidate j
    g_a, g_b = F.avg_pool2d(f_a, 2), F.avg_pool2d(f_b, 2)
    # eq. 2: shift r is a turn of 2 pi r / R, counter-clockwise on the display for polar_sign +1
    angle = encoder.cfg.polar_sign * cand.reshape(-1).to(x_a.dtype) * (TWO_PI / R)
    g_a, g_b, c_a_m, c_b_m, s_m = (v.repeat_interleave(m, 0) for v in (g_a, g_b, c_a, c_b, r_b / r_a))
    c_reg, s_reg, score = register(g_a, g_b, c_a_m, c_b_m, s_m, angle)
    centres, radii, score = c_reg.view(n, m, 2), s_reg.view(n, m) * r_a[:, None], score.view(n, m)
    # view b's latent at each candidate's registered placement (one batch), and eq. 7's plain-cosine
    # peak within +-sep bins of that candidate: the latents' own vote beside the images'
    z_bs = encoder._polar_stack(f_b.repeat_interleave(m, 0), centres.reshape(-1, 2), radii.reshape(-1))
    z_bs = z_bs.view(n, m, R)
    sim = circular_similarity(z_a.repeat_interleave(m, 0), z_bs.reshape(n * m, R), centre=False).view(n, m, R)
    d = (torch.arange(R, device=x_a.device)[None, None] - cand[:, :, None] + R // 2) % R - R // 2
    inwin = d.abs() <= sep
    peak = window_peak(sim, inwin)
    vote = score + peak
    pf_a, pf_b = pf.split(n)
    chosen = vote.argmax(1)
    rows = torch.arange(n, device=x_a.device)
    z_b2 = z_bs[rows, chosen]
    win = rows * m + chosen  # the winner's row of the (n * m) batch
    info = {
        "candidates": cand,
        "scores": score,
        "peaks": peak,
        "chosen": chosen,
        "window": cand[rows, chosen],
        "similarities": sim,
        "agreement": mask_agreement(pf_a, pf_b, c_a, c_reg[win], s_reg[win], angle[win]),
        "centres": centres,
        "scales": s_reg.view(n, m),
    }
    return z_a, z_b2, info
