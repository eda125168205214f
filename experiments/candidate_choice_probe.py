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

``--more``: further votes tried on the same candidates and placements (each added to score + peak, or
replacing the score): the two masks' agreement (:func:`~ros2_circlat.registration.mask_agreement`) at
each candidate's placement; the registration cosine read at the model's 64 px input and at the 128 px
frame instead of at 32 px; that cosine on image gradients; and, for the shipped choice, the AUROC
(within 10 degrees of the yaw, and of the grasp angle: pi-folded) of confidence variants: the posterior
mass, times the mask agreement (the shipped confidence), times the winner's registration cosine too.
"""

import argparse

import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.angles import TWO_PI, e_2pi, e_pi, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import FRAME, auroc, robot_pair_maker
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.inverse import estimate_from_similarity
from ros2_circlat.preprocess import fit_image, to_tensor, with_channels
from ros2_circlat.registration import _cosine, mask_agreement, verified_latents, warp_onto, window_bins

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("model")
src = ap.add_mutually_exclusive_group(required=True)
src.add_argument("--coil", help="unseen COIL-20 objects 11-20 (real, grey) from this folder")
src.add_argument("--poseset", help="instead: the pose set's synthetic test objects at their own poses")
ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
ap.add_argument("--pairs", type=int, default=200)
ap.add_argument("--more", action="store_true", help="further votes and confidence variants (docstring)")
a = ap.parse_args()
torch.set_num_threads(2)
model, _ = load_checkpoint(a.model)
model.eval()
enc = model.encoder
enc.cfg.inference = enc.cfg.with_inference(mask_rotations=4).inference
model.cfg = enc.cfg
R, sep = enc.cfg.R, window_bins(enc.cfg.R)
make_pairs = robot_pair_maker(a.coil, a.poseset, a.pairs)


def images(ims):
    return model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))


def frames(ims):
    """The 128 px frames themselves, normalised as the model's input (3 channels)."""
    return model.normalise(to_tensor(np.stack([with_channels(im, 3) for im in ims])))


def _gradients(f):
    gx = F.pad(f[..., :, 1:] - f[..., :, :-1], (0, 1))
    gy = F.pad(f[..., 1:, :] - f[..., :-1, :], (0, 0, 0, 1))
    return torch.cat([gx, gy], 1)


@torch.no_grad()
def votes(ref, cur):
    """Candidates (n, m), their three votes (n, m) each, the re-placed similarity curves (n, m, R), as
    :func:`~ros2_circlat.registration.verified_latents` computes them (with ``intersect``), and with
    ``--more`` the further votes (n, m) and the shipped confidence's parts, in a dict."""
    xa, xb = images(ref), images(cur)
    _, _, info = verified_latents(enc, xa, xb, 6, fourier_mellin=True, intersect=True)
    out = [info[k].numpy() for k in ("candidates", "scores", "peaks", "cut_peaks", "similarities")]
    more: dict = {}
    if a.more:
        n, m = info["candidates"].shape
        angle = enc.cfg.polar_sign * info["candidates"].reshape(-1).to(xa.dtype) * (TWO_PI / R)
        x = torch.cat([xa, xb])
        pf, c, _ = enc.inference_placement(x)
        (pf_a, pf_b), (c_a, _) = pf.split(n), c.split(n)
        c_a_m, c_b, s_b = c_a.repeat_interleave(m, 0), info["centres"].reshape(-1, 2), info["scales"].reshape(-1)

        def laid(feat_a, feat_b):  # each candidate's cosine of view a's features and view b's laid on them
            fa, fb = feat_a.repeat_interleave(m, 0), feat_b.repeat_interleave(m, 0)
            return _cosine(fa[:, None], warp_onto(fb, c_a_m, c_b[:, None], s_b[:, None], angle)).view(n, m).numpy()

        f_a, f_b = enc._features(xa, pf_a), enc._features(xb, pf_b)
        up = lambda p: F.interpolate(p, size=(FRAME, FRAME), mode="bilinear", align_corners=False)  # noqa: E731
        h_a, h_b = enc._features(frames(ref), up(pf_a)), enc._features(frames(cur), up(pf_b))
        more = {
            "agreement": mask_agreement(
                pf_a.repeat_interleave(m, 0), pf_b.repeat_interleave(m, 0), c_a_m, c_b, s_b, angle
            )
            .view(n, m)
            .numpy(),
            "cos64": laid(f_a, f_b),
            "cos128": laid(h_a, h_b),
            "grad128": laid(_gradients(h_a[:, :-1]), _gradients(h_b[:, :-1])),
        }
    return (*out, more)


def readout(sim, cand, choice):
    rows = np.arange(len(cand))
    s = sim[rows, choice].astype(np.float64)
    return estimate_from_similarity(s, window=cand[rows, choice], window_bins=sep).yaw


rows_out: dict[str, list] = {}
aurocs: dict[str, list] = {}
for sd in a.seeds:
    ps = make_pairs(sd)
    parts = [votes(ps.ref[i : i + 50], ps.cur[i : i + 50]) for i in range(0, len(ps.ref), 50)]
    cand, score, peak, cut, sim = (np.concatenate([np.asarray(p[k]) for p in parts]) for k in range(5))
    more = {k: np.concatenate([p[5][k] for p in parts]) for k in parts[0][5]}
    cand_deg = np.degrees(np.abs(np.arcsin(np.abs(np.sin(wrap_pi(shift_to_angle(cand, R)) - ps.alpha[:, None])))))
    # the oracle: the candidate whose own readout is nearest the truth (E_pi, blind to flips)
    each = np.stack([readout(sim, cand, np.full(len(cand), j)) for j in range(cand.shape[1])], 1)
    oracle = e_pi(ps.alpha[:, None], each).argmin(1)
    choices = {
        "score + peak (shipped)": (score + peak).argmax(1),
        "score + peak + cut peak (verify_intersect)": (score + peak + cut).argmax(1),
        "oracle: the candidate whose readout is best (E_pi)": oracle,
    }
    if a.more:
        choices.update(
            {
                "score + peak + mask agreement": (score + peak + more["agreement"]).argmax(1),
                "registration cosine at 64 px + peak": (more["cos64"] + peak).argmax(1),
                "registration cosine at 128 px + peak": (more["cos128"] + peak).argmax(1),
                "cosine of gradients at 128 px + peak": (more["grad128"] + peak).argmax(1),
            }
        )
    for name, ch in choices.items():
        y = readout(sim, cand, ch)
        rows_out.setdefault(name, []).append((e_pi(ps.alpha, y).mean(), e_2pi(ps.alpha, y).mean()))
    e_ship = e_pi(ps.alpha, readout(sim, cand, choices["score + peak (shipped)"]))
    if a.more:  # the shipped choice's confidence variants, their AUROC for the yaw and the grasp
        ch = choices["score + peak (shipped)"]
        rows = np.arange(len(ch))
        est = estimate_from_similarity(sim[rows, ch].astype(np.float64), window=cand[rows, ch], window_bins=sep)
        deg = np.degrees(np.abs(wrap_pi(est.yaw - ps.alpha)))
        agr, sc = more["agreement"][rows, ch], np.clip(score[rows, ch], 0.0, 1.0)
        for name, conf in (
            ("posterior mass", est.confidence),
            ("mass x mask agreement (shipped)", est.confidence * agr),
            ("mass x mask agreement x registration cosine", est.confidence * agr * sc),
        ):
            aurocs.setdefault(name, []).append((auroc(conf, deg <= 10), auroc(conf, np.minimum(deg, 180 - deg) <= 10)))
    none_right = ~(cand_deg <= 10).any(1)
    rows_out.setdefault("share of the shipped E_pi in pairs with no candidate within 10 deg", []).append(
        (e_ship[none_right].sum() / max(e_ship.sum(), 1e-12), none_right.mean())
    )
    d_ship = np.degrees(
        np.abs(np.arcsin(np.abs(np.sin(wrap_pi(readout(sim, cand, choices["score + peak (shipped)"]) - ps.alpha)))))
    )
    beyond = d_ship > 10  # the shipped answers beyond 10 degrees (mod 180)
    rows_out.setdefault("share of the shipped E_pi in its answers beyond 10 deg (mod 180)", []).append(
        (e_ship[beyond].sum() / max(e_ship.sum(), 1e-12), beyond.mean())
    )
print(f"\n{a.model}: mask_rotations 4, 6 + 2 candidates, seeds {a.seeds}, {a.pairs} pairs each\n")
print("| candidate chosen by | E_pi per seed | E_2pi per seed |")
print("|---|---|---|")
for name, v in rows_out.items():
    if name.startswith("share"):
        print(f"| {name} | {' / '.join(f'{x:.0%}' for x, _ in v)} | (pairs: {' / '.join(f'{y:.0%}' for _, y in v)}) |")
    else:
        print(f"| {name} | {' / '.join(f'{x:.4f}' for x, _ in v)} | {' / '.join(f'{y:.4f}' for _, y in v)} |")
if aurocs:
    print(
        "\n| confidence of the shipped choice | AUROC yaw within 10 deg per seed | AUROC grasp within 10 deg per seed |"
    )
    print("|---|---|---|")
    for name, v in aurocs.items():
        print(f"| {name} | {' / '.join(f'{x:.3f}' for x, _ in v)} | {' / '.join(f'{y:.3f}' for _, y in v)} |")
