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
2. for each candidate angle, :func:`register` moves view b's grid centre (by every whole px of the
   features, two of the 64 px input, up to 8 px of the input, then up to 2 px about the best, each
   refined to a fraction of a px) and scales
   its radius (0.9-1.1, then 0.95-1.05) to maximise the cosine between view a's features (its masked,
   normalised image and its mask, at half the input's resolution) and view b's, turned back by that
   angle about b's centre onto a's (:func:`warp_onto`); every move of one radius factor is scored at
   once by an FFT correlation (:func:`shift_cosines`);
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

# the two rounds of the search: view b's grid centre moved by every whole px up to this far (px of the
# features registered: verified_latents registers at half the model's input resolution, where one is
# two px of the input), the best refined to a fraction of a px, for each of these radius factors
COARSE = (4, (0.9, 1.0, 1.1))
FINE = (1, (0.95, 1.0, 1.05))
# how many of the best-registered candidates get view b's latent again at their placement (the polar
# stack, most of the verified path's time): the others cannot win the vote
RELAID = 4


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


def shift_cosines(feat_a: torch.Tensor, laid: torch.Tensor, reach: int) -> torch.Tensor:
    """The cosine of view a's features (n, c, h, w) with each of ``laid`` (n, m, c, h, w) moved by every
    whole px (dx, dy) up to ``reach``: out[i, j, reach + dy, reach + dx] = cos(a(u), laid[i, j](u + (dx,
    dy))), zeros beyond the frame. All the moves at once: the products by one FFT correlation, the moved
    energies by an integral image (where one warp per move did the same work (2 reach + 1)^2 times).
    -> (n, m, 2 reach + 1, 2 reach + 1)."""
    n, _, _, h, w = laid.shape
    k = 2 * reach + 1
    padded = F.pad(laid, (reach, reach, reach, reach))  # (n, m, c, H, W)
    H, W = h + 2 * reach, w + 2 * reach
    fa = torch.fft.rfft2(F.pad(feat_a, (0, W - w, 0, H - h)))[:, None]  # a at the top left, zeros after
    dot = torch.fft.irfft2((fa.conj() * torch.fft.rfft2(padded)).sum(2), s=(H, W))[..., :k, :k]
    sq = padded.pow(2).sum(2)  # (n, m, H, W); its integral image gives every window's energy
    ii = F.pad(sq.cumsum(2).cumsum(3), (1, 0, 1, 0))
    energy = ii[..., h:, w:] - ii[..., :k, w:] - ii[..., h:, :k] + ii[..., :k, :k]
    norm_a = feat_a.pow(2).sum((1, 2, 3)).sqrt().view(n, 1, 1, 1)
    return dot / (norm_a * energy.clamp_min(0).sqrt() + 1e-6)


def _vertex(left: torch.Tensor, mid: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
    """The vertex of the parabola through (-1, left), (0, mid), (1, right), clipped to +-0.5 (0 where flat)."""
    den = left - 2 * mid + right
    off = torch.where(den < -1e-9, 0.5 * (left - right) / den.clamp_max(-1e-9), torch.zeros_like(mid))
    return off.clamp(-0.5, 0.5)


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
    cosine (n,). Each round (:data:`COARSE`, then :data:`FINE` about the coarse winner) lays b on a once
    per radius factor and scores every whole-px move of it up to the round's reach at once
    (:func:`shift_cosines`); the best move, refined to a fraction of a px by a parabola through its
    neighbours, becomes b's centre (a move t in a's frame is the centre moved by scale Rot(angle) t).
    The returned cosine is that of b laid at the final placement."""
    n, _, h, w = feat_a.shape
    ar = torch.arange(n, device=feat_a.device)
    co, si = torch.cos(angle), torch.sin(angle)
    for reach, factors in rounds:
        fac = torch.tensor(factors, dtype=feat_a.dtype, device=feat_a.device)
        cands_s = scale[:, None] * fac[None]  # (n, f)
        laid = warp_onto(feat_b, centre_a, centre_b[:, None].expand(-1, len(factors), -1), cands_s, angle)
        cos = shift_cosines(feat_a, laid, reach)  # (n, f, k, k)
        k = 2 * reach + 1
        j = cos.reshape(n, -1).argmax(1)
        fj, iy, ix = j // (k * k), (j // k) % k, j % k
        best = cos[ar, fj]  # (n, k, k)

        def at(y, x, best=best, k=k):
            return best[ar, y.clamp(0, k - 1), x.clamp(0, k - 1)]

        sub_x = torch.where((ix > 0) & (ix < k - 1), _vertex(at(iy, ix - 1), at(iy, ix), at(iy, ix + 1)), 0.0)
        sub_y = torch.where((iy > 0) & (iy < k - 1), _vertex(at(iy - 1, ix), at(iy, ix), at(iy + 1, ix)), 0.0)
        tx = (ix - reach).to(feat_a.dtype) + sub_x
        ty = (iy - reach).to(feat_a.dtype) + sub_y
        scale = cands_s[ar, fj]
        # in grid units (2 / w per px), turned by Rot(angle) and scaled into b's frame (warp_onto)
        dx, dy = tx * (2.0 / w), ty * (2.0 / h)
        centre_b = centre_b + scale[:, None] * torch.stack([co * dx + si * dy, co * dy - si * dx], 1)
    final = warp_onto(feat_b, centre_a, centre_b[:, None], scale[:, None], angle)
    return centre_b, scale, _cosine(feat_a[:, None], final)[:, 0]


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
    re-placement (-inf for the candidates beyond the :data:`RELAID` best-registered, not re-placed),
    ``chosen`` (n,) the winning candidate's index (highest score + peak) and ``window`` (n,) its shift
    (``verify_window`` reads eq. 7 within :func:`window_bins` of it).
    The estimate is read from the reference's latent and the winner's re-placed one.
    ``info["similarities"]`` (n, m, R): eq. 7's plain-cosine curves of the reference's latent and each
    candidate's re-placed one (NaN for those not re-placed).
    ``info["agreement"]`` (n,): the two masks' :func:`mask_agreement` at the winner's placement;
    ``info["half_turn_agreement"]`` (n,) the same with the winner's angle turned by half a turn (a
    silhouette that fits as well that way cannot tell the answer from its half turn).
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
    # view b's latent at the registered placement of each of the RELAID best-registered candidates (one
    # batch), and eq. 7's plain-cosine peak within +-sep bins of that candidate: the latents' own vote
    # beside the images' (the others' peaks are -inf: they cannot win)
    kept = score.topk(min(RELAID, m), 1).indices  # (n, q)
    q = kept.shape[1]
    rows_q = torch.arange(n, device=x_a.device)[:, None]
    z_q = encoder._polar_stack(
        f_b.repeat_interleave(q, 0), centres[rows_q, kept].reshape(-1, 2), radii[rows_q, kept].reshape(-1)
    ).view(n, q, R)
    sim_q = circular_similarity(z_a.repeat_interleave(q, 0), z_q.reshape(n * q, R), centre=False).view(n, q, R)
    d = (torch.arange(R, device=x_a.device)[None, None] - cand[rows_q, kept][:, :, None] + R // 2) % R - R // 2
    peak = torch.full_like(score, -math.inf)
    peak[rows_q, kept] = window_peak(sim_q, d.abs() <= sep)
    sim = torch.full((n, m, R), math.nan, dtype=sim_q.dtype, device=x_a.device)
    sim[rows_q, kept] = sim_q
    z_bs = torch.zeros(n, m, R, dtype=z_q.dtype, device=x_a.device)
    z_bs[rows_q, kept] = z_q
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
        "half_turn_agreement": mask_agreement(pf_a, pf_b, c_a, c_reg[win], s_reg[win], angle[win] + math.pi),
        "centres": centres,
        "scales": s_reg.view(n, m),
    }
    return z_a, z_b2, info
