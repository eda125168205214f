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

"""How should eq. 7's candidates be verified? The choices behind ``verify_candidates`` (issue 10).

    python3 experiments/verify_probe.py MODEL.pt (--coil COIL20_DIR | --poseset POSESET) [--mask-rotations 4]
        [--grid-radius rms] [--candidates 6] [--flip-pairs] [--full-res] [--seeds 0 1 2 3] [--pairs 200]

Robot-level pairs of unseen COIL-20 objects 11-20 (``coil_pairs`` with the given seeds, test textures),
or with ``--poseset`` of the pose set's synthetic test objects at their own poses (``poseset_pairs``;
both from ``robot_pair_maker``),
each pair's candidates the one-pass eq. 7 curve's highest peaks (:func:`~ros2_circlat.registration.candidate_shifts`),
each registered (:func:`~ros2_circlat.registration.register`, the current view onto the reference) and
the current view's latent recomputed at the registered placement. The candidate is chosen by:

- the registration cosine alone ("verify"), or with the reverse registration added ("symmetric");
- the cosine plus eq. 7's plain-cosine peak within 12 degrees of the candidate after the re-placement
  ("+ peak", what ``verify_candidates`` does), or plus half of it;

and the angle is eq. 7 as written on the reference's latent and the chosen one (one row reads its
argmax only within 12 degrees of the chosen candidate instead). Last, the shipped choice's answers
more than 10 degrees off are counted by where they went wrong, and its error is split by the worse
view's own-mask IoU with the true mask (under 0.5, 0.5-0.7, 0.7 and more). ``--full-res``: also the candidates
scored, or given a last fine round of registration, at the input's resolution instead of half of it.
Prints E_pi per seed, their median and mean, and the median E_2pi.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))
from segmentation_probe import mask_iou  # noqa: E402

from ros2_circlat.angles import TWO_PI, shift_to_angle, wrap_pi  # noqa: E402
from ros2_circlat.bench.robustness import robot_pair_maker  # noqa: E402
from ros2_circlat.checkpoint import load_checkpoint  # noqa: E402
from ros2_circlat.metrics import e_2pi, e_pi
from ros2_circlat.model import circular_similarity  # noqa: E402
from ros2_circlat.preprocess import fit_image, to_tensor  # noqa: E402
from ros2_circlat.registration import (  # noqa: E402
    FINE,
    _cosine,
    candidate_shifts,
    fourier_mellin_shifts,
    register,
    warp_onto,
)

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("model")
src = ap.add_mutually_exclusive_group(required=True)
src.add_argument("--coil", help="unseen COIL-20 objects 11-20 (real, grey) from this folder")
src.add_argument("--poseset", help="instead: the pose set's synthetic test objects at their own poses")
ap.add_argument("--mask-rotations", type=int, default=4, choices=(1, 2, 4))
ap.add_argument("--grid-radius", default="rms", choices=("rms", "area"))
ap.add_argument("--candidates", type=int, default=6)
ap.add_argument(
    "--flip-pairs", action="store_true", help="candidates: the best candidates/2 peaks and each one turned by 180 deg"
)
ap.add_argument(
    "--full-res", action="store_true", help="also: candidates scored, or a last fine round, at the input's resolution"
)
ap.add_argument(
    "--fm-candidates",
    action="store_true",
    help="two more candidates: Fourier-Mellin on the two views' masked features, and it turned by 180 deg",
)
ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
ap.add_argument("--pairs", type=int, default=200)
a = ap.parse_args()
torch.set_num_threads(2)
model, _ = load_checkpoint(a.model)
model.eval()
R, enc, K = model.cfg.R, model.encoder, a.candidates
enc.cfg.inference = enc.cfg.with_inference(mask_rotations=a.mask_rotations, grid_radius=a.grid_radius).inference
sep = max(1, round(R / 30))
make_pairs = robot_pair_maker(a.coil, a.poseset, a.pairs)


def images(ims):
    return model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))


res: dict[str, list] = {}
failures: dict[str, int] = {}
iou_rows: dict[str, list] = {}
for sd in a.seeds:
    ps = make_pairs(sd)
    with torch.no_grad():
        xa, xb = images(ps.ref), images(ps.cur)
        pf_a, c_a, r_a = enc.inference_placement(xa)
        pf_b, c_b, r_b = enc.inference_placement(xb)
        f_a, f_b = enc._features(xa, pf_a), enc._features(xb, pf_b)
        z_a, z_b = enc._polar_stack(f_a, c_a, r_a), enc._polar_stack(f_b, c_b, r_b)
        g_a, g_b = F.avg_pool2d(f_a, 2), F.avg_pool2d(f_b, 2)
        if a.flip_pairs:
            best = candidate_shifts(circular_similarity(z_a, z_b, centre=False), K // 2, sep)
            cand = torch.cat([best, (best + R // 2) % R], 1)
        else:
            cand = candidate_shifts(circular_similarity(z_a, z_b, centre=False), K, sep)
        if a.fm_candidates:
            cand = torch.cat([cand, fourier_mellin_shifts(f_a, f_b, R)], 1)
        K = cand.shape[1]
        ar = torch.arange(len(xa))
        fwd, rev, peak, argmaxes, win, full, fine, fine_peak, fine_am = [], [], [], [], [], [], [], [], []
        for i in range(K):
            ang = enc.cfg.polar_sign * cand[:, i].float() * (TWO_PI / R)
            c, s, score = register(g_a, g_b, c_a, c_b, r_b / r_a, ang)
            _, _, score_rev = register(g_b, g_a, c_b, c_a, r_a / r_b, -ang)
            sim = circular_similarity(z_a, enc._polar_stack(f_b, c, s * r_a), centre=False)
            d = ((torch.arange(R)[None] - cand[:, i : i + 1] + R // 2) % R - R // 2).abs()
            peak.append(torch.where(d <= sep, sim, torch.tensor(-9.0)).amax(1))
            fwd.append(score)
            rev.append(score_rev)
            argmaxes.append(sim.argmax(1))
            win.append(torch.where(d <= sep, sim, torch.tensor(-9.0)).argmax(1))  # argmax within +-sep
            if a.full_res:  # the registered placement scored on the input-resolution features
                full.append(_cosine(f_a[:, None], warp_onto(f_b, c_a, c[:, None], s[:, None], ang))[:, 0])
                # and a last fine round there (offsets in px of the input)
                c2, s2, sc2 = register(f_a, f_b, c_a, c, s, ang, rounds=(FINE,))
                sim2 = circular_similarity(z_a, enc._polar_stack(f_b, c2, s2 * r_a), centre=False)
                fine.append(sc2)
                fine_peak.append(torch.where(d <= sep, sim2, torch.tensor(-9.0)).amax(1))
                fine_am.append(sim2.argmax(1))
        fw, rv, pk, am, wa = (torch.stack(v, 1) for v in (fwd, rev, peak, argmaxes, win))

        def final(choice, am=am, ar=ar):
            return wrap_pi(shift_to_angle(am[ar, choice].numpy(), R))

        one = circular_similarity(z_a, z_b, centre=False).argmax(1).numpy()
        out = {
            "one pass": wrap_pi(shift_to_angle(one, R)),
            "verify": final(fw.argmax(1)),
            "verify symmetric": final((fw + rv).argmax(1)),
            "verify + peak (verify_candidates)": final((fw + pk).argmax(1)),
            "verify symmetric + peak": final((fw + rv + pk).argmax(1)),
            "verify + 0.5 peak": final((fw + 0.5 * pk).argmax(1)),
            "verify + peak, eq. 7 read within the candidate's window": final((fw + pk).argmax(1), am=wa),
        }
        if a.full_res:
            fu, fi, fp, fa = (torch.stack(v, 1) for v in (full, fine, fine_peak, fine_am))
            out["full-res score + peak"] = final((fu + pk).argmax(1))
            out["half + full-res score + peak"] = final((fw + fu + pk).argmax(1))
            out["full-res fine round + its peak"] = final((fi + fp).argmax(1), am=fa)
            out["full-res fine round + its peak, half-res choice"] = final((fw + pk).argmax(1), am=fa)
    for k, y in out.items():
        res.setdefault(k, []).append((e_pi(ps.alpha, y).mean(), e_2pi(ps.alpha, y).mean()))
    # the shipped choice's answers more than 10 degrees off, by where they went wrong
    off = np.degrees(np.abs(wrap_pi(out["verify + peak (verify_candidates)"] - ps.alpha))) > 10
    cand_off = np.degrees(np.abs(wrap_pi(wrap_pi(shift_to_angle(cand.numpy(), R)) - ps.alpha[:, None])))
    chosen_right = cand_off[ar.numpy(), (fw + pk).argmax(1).numpy()] <= 10
    any_right = (cand_off <= 10).any(1)
    # and by the worse view's own-mask IoU with the true mask (both at the input's size)
    t_a, t_b = (
        F.adaptive_avg_pool2d(torch.from_numpy(m).float()[:, None], xa.shape[-1]) for m in (ps.ref_mask, ps.cur_mask)
    )
    worse = np.minimum(mask_iou(pf_a, t_a), mask_iou(pf_b, t_b))
    e_ship = e_pi(ps.alpha, out["verify + peak (verify_candidates)"])
    for lo, hi in ((0.0, 0.5), (0.5, 0.7), (0.7, 1.01)):
        sel = (worse >= lo) & (worse < hi)
        row = iou_rows.setdefault(f"{lo:.1f}-{min(hi, 1):.1f}", [0, 0.0, 0])
        row[0] += int(sel.sum())
        row[1] += float(e_ship[sel].sum())
        row[2] += int((off & sel).sum())
    for kind, sel in (
        ("the chosen candidate right, eq. 7 after re-placement elsewhere", off & chosen_right),
        ("a right candidate present, another chosen", off & ~chosen_right & any_right),
        ("no candidate within 10 degrees", off & ~any_right),
    ):
        failures[kind] = failures.get(kind, 0) + int(sel.sum())
flips = " (half of them the others turned by 180 deg)" if a.flip_pairs else ""
print(f"\n{a.model}: mask_rotations {a.mask_rotations}, grid_radius {a.grid_radius}, {K} candidates{flips},")
print(f"seeds {a.seeds}\n")
print("| choice | E_pi median | E_pi mean | per seed | E_2pi median |")
print("|---|---|---|---|---|")
for k, v in res.items():
    arr = np.array(v)
    seeds = " ".join(f"{x:.4f}" for x in arr[:, 0])
    print(f"| {k} | {np.median(arr[:, 0]):.4f} | {arr[:, 0].mean():.4f} | {seeds} | {np.median(arr[:, 1]):.4f} |")
n_off, n_all = sum(failures.values()), a.pairs * len(a.seeds)
print(f"\nthe shipped choice's answers more than 10 degrees off ({n_off} of {n_all}):")
for kind, n in failures.items():
    print(f"- {kind}: {n}")
total = sum(r[1] for r in iou_rows.values())
print("\nthe shipped choice's error by the worse view's own-mask IoU (thresholds 0.5):")
print("| worse IoU | pairs | E_pi mean | share of the error | > 10 deg |")
print("|---|---|---|---|---|")
for k, (n, e, o) in iou_rows.items():
    print(f"| {k} | {n} | {e / max(n, 1):.4f} | {e / max(total, 1e-12):.0%} | {o} |")
