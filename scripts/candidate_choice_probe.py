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

"""Where the verified estimates go wrong: the candidates or the choice among them (issue 10).

    python3 scripts/candidate_choice_probe.py MODEL.pt (--coil COIL20_DIR | --poseset POSESET)
        [--seeds 0 1] [--pairs 200]

Robot-level pairs as in ``verify_probe.py`` (unseen COIL-20 objects 11-20, or the pose set's synthetic
test objects at their own poses; test photographs), ``mask_rotations`` 4, ``verify_candidates`` 6 with
the two Fourier-Mellin candidates, the node's readout (eq. 7's peak within the chosen candidate's
window, sub-bin). Each candidate's votes are computed as :func:`~ros2_circlat.registration.verified_latents`
computes them: the registration cosine ("score"), eq. 7's peak of the re-placed latent within the
candidate's window ("peak"), and, as ``verify_intersect`` adds, that peak between the two views'
latents from their masks cut to their registered intersection ("cut peak"). Prints E_pi (and E_2pi) per
seed for the candidate chosen by score + peak (the shipped rule), by score + peak + cut peak
(``verify_intersect``), and by an oracle that knows the truth (the candidate whose readout is nearest it,
flips allowed: what a perfect choice among these candidates would score), and the share of the shipped rule's E_pi in
pairs where no candidate is within 10 degrees (mod 180): what better candidates, not a better choice,
would have to win.
"""

import argparse
import dataclasses
import math

import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.angles import TWO_PI, e_2pi, e_pi, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import robot_pair_maker
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.inverse import estimate_from_similarity
from ros2_circlat.model import circular_similarity
from ros2_circlat.preprocess import fit_image, to_tensor
from ros2_circlat.registration import (
    candidate_shifts,
    fourier_mellin_shifts,
    intersected_masks,
    register,
    window_bins,
)

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("model")
src = ap.add_mutually_exclusive_group(required=True)
src.add_argument("--coil", help="unseen COIL-20 objects 11-20 (real, grey) from this folder")
src.add_argument("--poseset", help="instead: the pose set's synthetic test objects at their own poses")
ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
ap.add_argument("--pairs", type=int, default=200)
a = ap.parse_args()
torch.set_num_threads(2)
model, _ = load_checkpoint(a.model)
model.eval()
enc = model.encoder
enc.cfg = dataclasses.replace(enc.cfg, mask_rotations=4)
model.cfg = enc.cfg
R, sep = enc.cfg.R, window_bins(enc.cfg.R)
make_pairs = robot_pair_maker(a.coil, a.poseset, a.pairs)


def images(ims):
    return model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))


def peak_in_window(sim, inwin):
    return torch.where(inwin, sim, torch.full_like(sim, -math.inf)).amax(2)


@torch.no_grad()
def votes(ref, cur):
    """Candidates (n, m), their three votes (n, m) each, and the re-placed similarity curves (n, m, R)."""
    xa, xb = images(ref), images(cur)
    n = len(xa)
    x = torch.cat([xa, xb])
    pf, c, r = enc.inference_placement(x)
    f = enc._features(x, pf)
    z = enc._polar_stack(f, c, r)
    (f_a, f_b), (c_a, c_b), (r_a, r_b), (z_a, _z_b), (pf_a, pf_b) = (v.split(n) for v in (f, c, r, z, pf))
    cand = candidate_shifts(circular_similarity(z_a, _z_b, centre=False), 6, sep)
    cand = torch.cat([cand, fourier_mellin_shifts(f_a, f_b, R)], 1)
    m = cand.shape[1]

    def rep(v):
        return v.repeat_interleave(m, 0)

    angle = enc.cfg.polar_sign * cand.reshape(-1).float() * (TWO_PI / R)
    c_reg, s_reg, score = register(
        rep(F.avg_pool2d(f_a, 2)), rep(F.avg_pool2d(f_b, 2)), rep(c_a), rep(c_b), rep(r_b / r_a), angle
    )
    z_bs = enc._polar_stack(rep(f_b), c_reg, s_reg * rep(r_a))
    sim = circular_similarity(rep(z_a), z_bs, centre=False).view(n, m, R)
    d = (torch.arange(R)[None, None] - cand[:, :, None] + R // 2) % R - R // 2
    inwin = d.abs() <= sep
    cut_a, cut_b, _ = intersected_masks(rep(pf_a), rep(pf_b), rep(c_a), c_reg, s_reg, angle)
    cuts = torch.cat([cut_a, cut_b])
    c_cut, r_cut = enc.placement(F.avg_pool2d(cuts, 2))
    z_cut = enc._polar_stack(enc._features(torch.cat([rep(xa), rep(xb)]), cuts), c_cut, r_cut)
    sim_cut = circular_similarity(*z_cut.split(n * m), centre=False).view(n, m, R)
    return cand.numpy(), score.view(n, m), peak_in_window(sim, inwin), peak_in_window(sim_cut, inwin), sim.numpy()


def readout(sim, cand, choice):
    rows = np.arange(len(cand))
    s = sim[rows, choice].astype(np.float64)
    return estimate_from_similarity(s, window=cand[rows, choice], window_bins=sep).yaw


rows_out: dict[str, list] = {}
for sd in a.seeds:
    ps = make_pairs(sd)
    parts = [votes(ps.ref[i : i + 50], ps.cur[i : i + 50]) for i in range(0, len(ps.ref), 50)]
    cand, score, peak, cut, sim = (np.concatenate([np.asarray(p[k]) for p in parts]) for k in range(5))
    cand_deg = np.degrees(np.abs(np.arcsin(np.abs(np.sin(wrap_pi(shift_to_angle(cand, R)) - ps.alpha[:, None])))))
    # the oracle: the candidate whose own readout is nearest the truth (E_pi, blind to flips)
    each = np.stack([readout(sim, cand, np.full(len(cand), j)) for j in range(cand.shape[1])], 1)
    oracle = e_pi(ps.alpha[:, None], each).argmin(1)
    choices = {
        "score + peak (shipped)": (score + peak).argmax(1),
        "score + peak + cut peak (verify_intersect)": (score + peak + cut).argmax(1),
        "oracle: the candidate whose readout is best (E_pi)": oracle,
    }
    for name, ch in choices.items():
        y = readout(sim, cand, ch)
        rows_out.setdefault(name, []).append((e_pi(ps.alpha, y).mean(), e_2pi(ps.alpha, y).mean()))
    e_ship = e_pi(ps.alpha, readout(sim, cand, choices["score + peak (shipped)"]))
    none_right = ~(cand_deg <= 10).any(1)
    rows_out.setdefault("share of the shipped E_pi in pairs with no candidate within 10 deg", []).append(
        (e_ship[none_right].sum() / max(e_ship.sum(), 1e-12), none_right.mean())
    )
print(f"\n{a.model}: mask_rotations 4, 6 + 2 candidates, seeds {a.seeds}, {a.pairs} pairs each\n")
print("| candidate chosen by | E_pi per seed | E_2pi per seed |")
print("|---|---|---|")
for name, v in rows_out.items():
    if name.startswith("share"):
        print(f"| {name} | {' / '.join(f'{x:.0%}' for x, _ in v)} | (pairs: {' / '.join(f'{y:.0%}' for _, y in v)}) |")
    else:
        print(f"| {name} | {' / '.join(f'{x:.4f}' for x, _ in v)} | {' / '.join(f'{y:.4f}' for _, y in v)} |")
