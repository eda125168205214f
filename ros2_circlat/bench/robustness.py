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

"""``circlat bench robustness``: accuracy when each image of a pair is perturbed on its own.

Data the project has: real COIL-20 objects turned in-plane by continuous angles (never trained
on), and the synthetic N5 test objects at their own turntable poses. Every perturbation family of
:func:`..data.perturb.sweep_families` is swept in magnitude; every method sees the same pairs:

- circular-latent checkpoints (the default model, any ``--model LABEL=PATH``), scored with eq. 7
  as written (integer argmax of the plain cosine) and, in their own columns, with the sub-bin
  readout (mean-centred latents, parabolic peak) that the node publishes;
- the same architecture untrained (random weights): what the design gives without learning;
- polar phase correlation about the object's centroid, Fourier-Mellin, principal axis (moments).

Writes a Markdown table, JSON, sensitivity curves (E_pi against magnitude, one line per method) and
the confidence ROC of the default model on the robot level (AUROC for "within 10 degrees", error of
the kept pairs at 90 % and 50 % coverage).
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..angles import shift_to_angle, wrap_pi
from ..checkpoint import load_checkpoint
from ..data.perturb import render, sweep_families, to_uint8
from ..data.textures import TEST_TEXTURES, coil_sources, make_sources, parse_objects, texture_bank
from ..errors import CirclatError
from ..estimator import SHARED_INFERENCE, Estimator
from ..inverse import inverse_estimate
from ..metrics import angle_error_summary, auroc, confidence_summary
from ..model import ForwardNetwork, circular_similarity, placement_similarity
from ..pipeline import PairPipeline, Segment, Settings, View, cut
from .baselines import fourier_mellin, moments_angle, polar_phase_correlation

FRAME = 128  # rendered frame side in pixels (what a camera crop would hand the node)


@dataclass
class PairSet:
    """uint8 pairs (n, S, S, c), the true rotation from reference to current (radians), and each
    view's true object mask (n, S, S) bool: what a perfect segmenter would hand the node; for pose-set
    pairs also each pair's object (index into the pose set)."""

    ref: np.ndarray
    cur: np.ndarray
    alpha: np.ndarray
    ref_mask: np.ndarray | None = None
    cur_mask: np.ndarray | None = None
    objects: np.ndarray | None = None


def camera_frames(src, mask, rot, p, size: int, gen, backgrounds, distractors) -> tuple[np.ndarray, np.ndarray]:
    """uint8 views (n, size, size, c) and their object masks (n, size, size) bool: rendered at twice
    the size and area-averaged (no aliasing), then through JPEG when the perturbation asks for it."""
    v = render(src, mask, rot, p, 2 * size, gen, backgrounds, distractors)
    masks = torch.nn.functional.avg_pool2d(v.masks, 2)[:, 0].numpy() > 0.5
    return to_uint8(torch.nn.functional.avg_pool2d(v.images, 2), p.jpeg), masks


def coil_pairs(sources, p, n: int, seed: int, backgrounds, size: int = FRAME) -> PairSet:
    """In-plane pairs at continuous angles: base angle U(0, 2 pi), relative angle U(-pi, pi)."""
    si, sm = sources
    g = torch.Generator().manual_seed(seed)
    j = torch.randint(len(si), (n,), generator=g)
    t = torch.rand(n, generator=g) * 2 * math.pi
    alpha = (torch.rand(n, generator=g) * 2 - 1) * math.pi
    (a, ma), (b, mb) = (
        camera_frames(si[j], sm[j], t, p, size, g, backgrounds, (si, sm)),
        camera_frames(si[j], sm[j], t + alpha, p, size, g, backgrounds, (si, sm)),
    )
    return PairSet(a, b, alpha.double().numpy(), ma, mb)


def poseset_test_objects(ps) -> tuple[np.ndarray, int, dict[str, str]]:
    """A pose set's test objects (fold 0) as the bench scores them: those whose renders carry a shape
    (:func:`~ros2_circlat.data.poseset.degenerate_objects` leaves the others out), their pose sign
    (:func:`~ros2_circlat.training.train.detect_pose_sign`), and the left-out test objects with the reason."""
    from ..data.poseset import degenerate_objects
    from ..training.train import detect_pose_sign

    _, test_idx = ps.split(0)
    bad = {k: v for k, v in degenerate_objects(ps).items() if k in {ps.objects[i] for i in test_idx}}
    if bad:
        test_idx = np.array([i for i in test_idx if ps.objects[i] not in bad])
    return test_idx, detect_pose_sign(ps, test_idx), bad


def poseset_pairs(ps, objects, p, n: int, seed: int, backgrounds, pose_sign: int = 1, size: int = FRAME) -> PairSet:
    """Turntable pairs of the given objects' own poses (pose p -> p + q), a shared continuous
    in-plane base angle, every image perturbed on its own."""
    g = torch.Generator().manual_seed(seed)
    P = ps.n_poses
    o = objects[torch.randint(len(objects), (n,), generator=g).numpy()]
    p1 = torch.randint(P, (n,), generator=g).numpy()
    q = torch.randint(P, (n,), generator=g).numpy()
    t = torch.rand(n, generator=g) * 2 * math.pi
    ia, ma = make_sources(ps.images[o, p1], pad=1.6)
    ib, mb = make_sources(ps.images[o, (p1 + q) % P], pad=1.6)
    (a, ka), (b, kb) = (
        camera_frames(ia, ma, t, p, size, g, backgrounds, (ia, ma)),
        camera_frames(ib, mb, t, p, size, g, backgrounds, (ia, ma)),
    )
    return PairSet(a, b, wrap_pi(pose_sign * shift_to_angle(q, P)), ka, kb, o)


def level_bank(bank: torch.Tensor, p) -> torch.Tensor:
    """The test photographs (``texture_bank("test")``, in ``TEST_TEXTURES`` order) a perturbation level
    draws its backgrounds from: all of them, or with ``p.texture`` only the one of that name (the
    "robot backgrounds" family: which backgrounds the error comes from)."""
    if not p.texture:
        return bank
    if p.texture not in TEST_TEXTURES:
        raise CirclatError(
            f"perturbation texture {p.texture!r} is not one of the bench's test photographs; allowed: "
            f"{', '.join(TEST_TEXTURES)} (or empty: any of them)."
        )
    i = TEST_TEXTURES.index(p.texture)
    return bank[i : i + 1]


def robot_pair_maker(coil: str | None, poseset: str | None, n: int) -> Callable[[int], PairSet]:
    """The probe scripts' robot-level pairs (each view perturbed on its own, the test photographs): of
    the unseen COIL-20 objects 11-20 in the folder ``coil``, or else of the pose set ``poseset``'s shaped
    test objects at their own poses (:func:`poseset_test_objects`); ``n`` pairs, a function of the seed."""
    from ..data.perturb import ROBOT
    from ..data.poseset import load_poseset

    bank = texture_bank("test")
    if coil:
        srcs = coil_sources(coil, objects=list(range(11, 21)))
        return lambda seed: coil_pairs(srcs, ROBOT, n, seed, bank)
    if not poseset:
        raise CirclatError("robot pairs need a COIL-20 folder or a pose set.")
    ps = load_poseset(poseset)
    test_idx, sign, _ = poseset_test_objects(ps)
    return lambda seed: poseset_pairs(ps, test_idx, ROBOT, n, seed, bank, sign)


# --------------------------------------------------------------------------- methods
def segmenter_error(masks: np.ndarray, seed: int, max_px: int = 4) -> np.ndarray:
    """Masks as an imperfect segmenter would give them: each grown or shrunk by 0..max_px pixels
    (of the 128 px frame) and shifted by up to max_px/2, independently per view."""
    import cv2

    rng = np.random.default_rng(seed)
    out = np.empty_like(masks)
    for i, m in enumerate(masks.astype(np.uint8)):
        k = int(rng.integers(-max_px, max_px + 1))
        if k:
            ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * abs(k) + 1, 2 * abs(k) + 1))
            m = cv2.dilate(m, ker) if k > 0 else cv2.erode(m, ker)
        dx, dy = (int(v) for v in rng.integers(-max_px // 2, max_px // 2 + 1, 2))
        out[i] = np.roll(m, (dy, dx), (0, 1)) > 0
    return out


def node_crop(imgs: np.ndarray, masks: np.ndarray, crop: str, scale: float = 2.0) -> list[np.ndarray]:
    """What the node's ``crop`` parameter does to each view, given the view's object mask: ``roi``
    crops about the mask's bounding box (a detector's box), ``mask`` also erases the background;
    ``mask-noisy`` does the same with :func:`segmenter_error` masks."""
    return [v.image for v in node_views(imgs, masks, crop, scale)]


def node_views(imgs: np.ndarray, masks: np.ndarray, crop: str, scale: float = 2.0) -> list[View]:
    """Each view cut out by the pipeline's crop (:func:`~..pipeline.cut`) from its true mask (or,
    ``mask-noisy``, its :func:`segmenter_error` mask; ``roi``: the mask's bounding box, as a detector
    would give it); a view with no mask pixel (fully occluded) is the whole frame."""
    if crop == "mask-noisy":
        masks = segmenter_error(masks, seed=int(masks.sum()) % 2**31)
    out = []
    for img, m in zip(imgs, masks):
        ys, xs = np.nonzero(m)
        if crop == "none" or len(xs) == 0:
            out.append(View(img))
        elif crop == "roi":
            x0, y0 = int(xs.min()), int(ys.min())
            out.append(cut(img, "roi", roi=(x0, y0, int(xs.max()) - x0 + 1, int(ys.max()) - y0 + 1), scale=scale))
        else:
            out.append(cut(img, "mask", Segment(m.astype(np.uint8) * 255), scale=scale))
    return out


class LatentMethod:
    """A circular-latent encoder run as the node runs it (:class:`~..pipeline.PairPipeline`, one pass):
    eq. 7 as written ("eq7") and the published estimate ("subbin", with its confidence). ``crop`` (roi |
    mask | mask-noisy) first cuts each view as the node's ``crop`` parameter would, from the view's
    true mask."""

    def __init__(
        self,
        model: ForwardNetwork,
        temperature: float = 0.1,
        crop: str = "none",
        peer_check: bool = False,
        second: Estimator | None = None,
    ):
        """``peer_check`` (with a mask crop): the estimate as the node publishes it with its
        ``peer_check`` parameter (:func:`~..classical.peer_check`). ``second``: the node's
        ``second_opinion`` (:func:`~..estimator.second_opinion`), asked about the pairs this model is
        unsure of."""
        node_crop_name = "mask" if crop == "mask-noisy" else crop
        self.pipe = PairPipeline(
            Settings(accuracy="fast", crop=node_crop_name, peer_check=peer_check, second_opinion=""), model=model
        )
        self.est = self.pipe.fast
        self.est.temperature = temperature
        self.est.second = second
        self.cfg = model.cfg
        self.temperature = temperature
        self.crop = crop
        self.peer_check = peer_check

    def encode(self, imgs, batch: int = 256) -> torch.Tensor:
        return torch.from_numpy(
            np.concatenate([self.est.encode(list(imgs[i : i + batch])) for i in range(0, len(imgs), batch)])
        )

    def encode_pairs(self, ref, cur, batch: int = 64) -> tuple[torch.Tensor, torch.Tensor, dict]:
        """:meth:`~.estimator.Estimator.encode_pair` in batches (``verify_candidates`` acts on pairs):
        (z_ref, z_cur, readout), readout the batches' per-pair ``verify_window`` windows and
        ``verify_agreement`` agreements, concatenated (else empty)."""
        zr, zc = [], []
        readout: dict = {}
        per_pair: dict[str, list[np.ndarray]] = {}
        for i in range(0, len(ref), batch):
            part: dict = {}
            z = self.est.encode_pair(list(ref[i : i + batch]), list(cur[i : i + batch]), readout=part)
            zr.append(z[0])
            zc.append(z[1])
            for k, v in part.items():
                if isinstance(v, np.ndarray):
                    per_pair.setdefault(k, []).append(v)
                else:
                    readout[k] = v  # window_bins: the same for every batch
        readout.update({k: np.concatenate(v) for k, v in per_pair.items()})
        return torch.from_numpy(np.concatenate(zr)), torch.from_numpy(np.concatenate(zc)), readout

    def __call__(self, pairs: PairSet) -> dict:
        readout: dict = {}
        if self.crop != "none":
            assert pairs.ref_mask is not None and pairs.cur_mask is not None  # crops come with masks
            ref = node_views(pairs.ref, pairs.ref_mask, self.crop)
            cur = node_views(pairs.cur, pairs.cur_mask, self.crop)
        else:
            ref, cur = [View(x) for x in pairs.ref], [View(x) for x in pairs.cur]
        if self.crop != "none" or self.cfg.inference.verify_candidates:
            zr, zc, readout = self.encode_pairs([v.image for v in ref], [v.image for v in cur])
        else:
            zr, zc = self.encode(pairs.ref), self.encode(pairs.cur)
        R = self.cfg.R
        if zr.ndim == 3:  # a placement search: eq. 7 (plain cosine) maximised over shift and placements
            return self._searched(zr, zc)
        plain = circular_similarity(zr, zc, centre=False).numpy()  # eq. 7: plain cosine, integer argmax
        eq7 = wrap_pi(shift_to_angle(plain.argmax(1), R))
        crop = self.pipe.settings.crop
        got = self.pipe.answers(self.est, zr.numpy(), zc.numpy(), readout, ref, cur, crop, "fast")
        yaw = np.array([a.yaw_image for a in got])
        conf = np.array([a.confidence for a in got])
        peak = np.array([a.peak for a in got])
        return {"eq7": yaw if self.peer_check else eq7, "subbin": yaw, "confidence": conf, "peak": peak}

    def _searched(self, zr: torch.Tensor, zc: torch.Tensor) -> dict:
        """(n, K, R) latents: the "eq7" column is argmax over shift and both views' placements of the
        plain cosine, the node's readout (:func:`inverse_estimate` on the same latents) the rest."""
        plain = placement_similarity(zr, zc, centre=False)
        best = plain.amax(2).argmax(1)
        eq7 = wrap_pi(shift_to_angle(plain[torch.arange(len(zr)), best].argmax(1).numpy(), self.cfg.R))
        res = inverse_estimate(zr, zc, temperature=self.temperature)
        return {"eq7": eq7, "subbin": res.yaw, "confidence": res.confidence, "peak": res.peak}


def classical(fn, crop: str = "none") -> Callable[[PairSet], dict]:
    """A training-free peer on the same pairs; ``crop`` as in :func:`node_crop`, resized to 64 px as
    the model's input is, so both see the same cut-out."""
    import cv2

    def run(pairs: PairSet) -> dict:
        if crop == "none":
            refs, curs = pairs.ref, pairs.cur
        else:

            def cut(ims, ms):
                return [
                    cv2.resize(np.ascontiguousarray(x), (64, 64), interpolation=cv2.INTER_AREA)
                    for x in node_crop(ims, ms, crop)
                ]

            refs, curs = cut(pairs.ref, pairs.ref_mask), cut(pairs.cur, pairs.cur_mask)
        return {"eq7": np.array([fn(a, b) for a, b in zip(refs, curs)])}

    return run


def untrained_like(model: ForwardNetwork, seed: int = 0) -> ForwardNetwork:
    torch.manual_seed(seed)
    return ForwardNetwork(model.cfg).eval()


def run_robustness(
    datasets: dict,
    models: dict[str, str],
    n_pairs: int = 200,
    seed: int = 0,
    families: list[str] | None = None,
    control: bool = True,
    out: str | None = None,
    progress: bool = True,
    log=print,
    coil_objects: list[int] | None = None,
    crops: tuple = ("roi", "mask", "mask-noisy"),
    mask_rotations: int = 4,
    placement_search: int = 0,
    verify_candidates: int = 0,
    second_opinion: str = "",
) -> dict:
    """datasets: {"coil20": COIL folder, "synth-n5": pose-set folder}; models: {label: checkpoint},
    the first is the default model (its untrained control, confidence, and the node's crop modes
    fed with each view's true box or mask are reported; an object-centred one also with the node's
    ``mask_rotations:=N``, N = ``mask_rotations``, 0 = not, and with ``placement_search:=K``, K =
    ``placement_search``, 0 = not; ``verify_candidates:=V``, V = ``verify_candidates``, 0 = not, alone and
    with the mask_rotations column's setting). ``second_opinion``: a checkpoint every model (not the
    untrained control) asks about its unsure pairs as the node's ``second_opinion`` does, run with
    that model's inference settings, in its own row and its crops' ('' = none)."""
    fams = sweep_families()
    if families:
        unknown = sorted(set(families) - set(fams))
        if unknown:
            raise CirclatError(f"unknown perturbation families {unknown}; known: {sorted(fams)}.")
        fams = {k: v for k, v in fams.items() if k in families or k == "clean"}
    methods: dict = {}
    rated = set(models)  # the methods whose confidence is rated: every model (and the first's test-time columns)
    for i, (label, path) in enumerate(models.items()):
        model, ck = load_checkpoint(path)
        temp = float((ck.get("train_config") or {}).get("loss", {}).get("temperature", 0.1))
        inf = model.cfg.inference
        second = (
            Estimator(second_opinion, inference={k: getattr(inf, k) for k in SHARED_INFERENCE})
            if second_opinion
            else None
        )
        methods[label] = LatentMethod(model, temp, second=second)
        if i == 0 and control:
            methods[f"{label} untrained"] = LatentMethod(untrained_like(model, seed), temp)
        centred, inf = model.cfg.preset == "centred", model.cfg.inference  # the one-pass model's settings
        if i == 0 and mask_rotations > 1 and centred and inf.mask_rotations == 1:
            tta = copy.deepcopy(model)
            tta.cfg.inference.mask_rotations = mask_rotations
            methods[f"{label} + mask_rotations:={mask_rotations}"] = LatentMethod(tta, temp)
            rated.add(f"{label} + mask_rotations:={mask_rotations}")
        if i == 0 and placement_search > 1 and centred and inf.placement_search == 1:
            srch = copy.deepcopy(model)
            srch.cfg.inference.placement_search = placement_search
            methods[f"{label} + placement_search:={placement_search}"] = LatentMethod(srch, temp)
            rated.add(f"{label} + placement_search:={placement_search}")
        if i == 0 and verify_candidates > 0 and centred and not inf.verify_candidates:
            rots = [1] + ([mask_rotations] if mask_rotations > 1 and inf.mask_rotations == 1 else [])
            for rot in rots:
                ver = copy.deepcopy(model)
                ver.cfg.inference.verify_candidates = verify_candidates
                ver.cfg.inference.mask_rotations = max(rot, inf.mask_rotations)
                name = f"{label} + " + (f"mask_rotations:={rot} + " if rot > 1 else "")
                methods[name + f"verify_candidates:={verify_candidates}"] = LatentMethod(ver, temp)
                rated.add(name + f"verify_candidates:={verify_candidates}")
        if i == 0 and crops:
            names = {
                "roi": "crop:=roi (true box)",
                "mask": "crop:=mask (true mask)",
                "mask-noisy": "crop:=mask (mask +-4 px)",
            }
            for crop in crops:
                methods[f"{label} + {names[crop]}"] = LatentMethod(model, temp, crop, second=second)
                if crop in ("mask", "mask-noisy"):  # as the node publishes it (peer_check, its default)
                    methods[f"{label} + {names[crop]} + peer check"] = LatentMethod(
                        model, temp, crop, True, second=second
                    )
                    rated.add(f"{label} + {names[crop]} + peer check")
            if control and "mask-noisy" in crops:
                methods[f"{label} untrained + {names['mask-noisy']}"] = LatentMethod(
                    untrained_like(model, seed), temp, "mask-noisy"
                )
    methods["polar correlation"] = classical(polar_phase_correlation)
    methods["Fourier-Mellin"] = classical(fourier_mellin)
    methods["moments"] = classical(moments_angle)
    if "mask-noisy" in crops:  # the peers given the same segmenter masks as the model
        methods["polar correlation + crop:=mask (mask +-4 px)"] = classical(polar_phase_correlation, "mask-noisy")
        methods["Fourier-Mellin + crop:=mask (mask +-4 px)"] = classical(fourier_mellin, "mask-noisy")
    bank = texture_bank("test")
    results: dict = {
        "n_pairs": n_pairs,
        "seed": seed,
        "frame_px": FRAME,
        "models": dict(models),
        "datasets": {},
        "coil_objects": coil_objects or "all",
        "second_opinion": second_opinion,
    }
    first = next(iter(models), None)
    for dname, dpath in datasets.items():
        if dname == "coil20":
            srcs = coil_sources(dpath, objects=coil_objects)
            make = lambda p, s, srcs=srcs: coil_pairs(srcs, p, n_pairs, s, level_bank(bank, p))  # noqa: E731
        else:
            from ..data.poseset import load_poseset

            ps = load_poseset(dpath)
            test_idx, sign, bad = poseset_test_objects(ps)
            if bad:
                log(
                    f"{dname}: {len(bad)} test objects left out, their renders carry no shape: "
                    + "; ".join(f"{k} ({v})" for k, v in bad.items())
                )
            results.setdefault("excluded_objects", {})[dname] = bad

            def make(p, s, ps=ps, t=test_idx, sg=sign) -> PairSet:
                return poseset_pairs(ps, t, p, n_pairs, s, level_bank(bank, p), sg)

        rows = []
        levels = [(f, lab, p) for f, lv in fams.items() for lab, p in lv]
        bar = tqdm(levels, desc=f"robustness {dname}", disable=not progress, dynamic_ncols=True)
        for li, (fam, lab, p) in enumerate(bar):
            pairs = make(p, seed + 1000 * li)
            row = {"family": fam, "level": lab, "perturbation": p.to_dict(), "methods": {}}
            for mname, fn in methods.items():
                t0 = time.perf_counter()
                est = fn(pairs)
                ms = (time.perf_counter() - t0) * 1e3 / len(pairs.alpha)
                entry = {"eq7": angle_error_summary(pairs.alpha, est["eq7"]), "ms_per_pair": ms}
                if "subbin" in est:
                    entry["subbin"] = angle_error_summary(pairs.alpha, est["subbin"])
                if mname in rated and "confidence" in est:
                    entry["confidence"] = confidence_summary(pairs.alpha, est["subbin"], est["confidence"], est["peak"])
                    if fam == "robot" and mname == first:
                        ok = np.degrees(np.abs(wrap_pi(est["subbin"] - pairs.alpha))) <= 10
                        row["_roc"] = (est["confidence"], ok)
                row["methods"][mname] = entry
            rows.append(row)
        results["datasets"][dname] = rows
    if out:
        write_outputs(results, Path(out))
    return results


def _cell(e: dict, key: str = "eq7") -> str:
    s = e.get(key)
    return "-" if s is None else f"{s['E_2pi']:.4f} / {s['E_pi']:.4f}"


def markdown(results: dict) -> str:
    lines = []
    for dname, rows in results["datasets"].items():
        names = list(rows[0]["methods"])
        heads = []
        for m in names:
            heads.append(f"{m} eq. 7")
            if "subbin" in rows[0]["methods"][m]:
                heads.append(f"{m} sub-bin")
        lines += [f"### {dname}: E_2pi / E_pi, {results['n_pairs']} pairs per level, seed {results['seed']}", ""]
        bad = results.get("excluded_objects", {}).get(dname)
        if bad:
            lines += [
                f"Test objects left out ({len(bad)}; their renders carry no shape, "
                "`data.poseset.degenerate_objects`): " + "; ".join(f"{k}: {v}" for k, v in bad.items()),
                "",
            ]
        lines += ["| family | level | " + " | ".join(heads) + " |", "|---|---|" + "---|" * len(heads)]
        for r in rows:
            cells = []
            for m in names:
                cells.append(_cell(r["methods"][m]))
                if "subbin" in r["methods"][m]:
                    cells.append(_cell(r["methods"][m], "subbin"))
            lines.append(f"| {r['family']} | {r['level']} | " + " | ".join(cells) + " |")
        conf = [
            (r["family"], r["level"], m, e["confidence"])
            for r in rows
            for m, e in r["methods"].items()
            if "confidence" in e
        ]
        if conf:
            lines += [
                "",
                "Confidence of each model (the published one, and the first's mask_rotations and "
                "placement_search columns: posterior "
                "mass within 10 deg; and the peak cosine), sub-bin readout: AUROC for 'within 10 deg' (nan: "
                "every pair was within) of the yaw, and of the grasp angle (pi-folded: a 180-degree flip is "
                "right there), E_pi of the most confident 90 % / 50 % of the pairs, the confidence's ECE for the "
                "grasp, and at the node's default confidence_threshold the share answered and of those right",
                "",
                "| family | level | model | AUROC confidence | AUROC confidence, grasp | AUROC peak | E_pi keep 90 % "
                "| E_pi keep 50 % | ECE grasp | answered | of them right |",
                "|---|---|---|---|---|---|---|---|---|---|---|",
            ]
            for fam, lev, m, c in conf:
                lines.append(
                    f"| {fam} | {lev} | {m} | {c['auroc_within_10']:.3f} | {c['auroc_grasp_within_10']:.3f} | "
                    f"{c['auroc_peak_within_10']:.3f} | "
                    f"{c['keep_90']['E_pi']:.4f} | {c['keep_50']['E_pi']:.4f} | {c['ece_grasp']:.3f} | "
                    f"{c['answered']:.3f} | {c['right_answered']:.3f} |"
                )
        lines.append("")
    return "\n".join(lines)


def write_outputs(results: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_file

    out.mkdir(parents=True, exist_ok=True)
    rocs = {}
    for dname, rows in results["datasets"].items():
        for r in rows:
            if "_roc" in r:
                rocs[dname] = r.pop("_roc")
    with atomic_file(out / "robustness.json", "w") as f:
        json.dump(results, f, indent=1)
    with atomic_file(out / "robustness.md", "w") as f:
        f.write(markdown(results))
    for dname, rows in results["datasets"].items():
        fams = [f for f in dict.fromkeys(r["family"] for r in rows) if f not in ("clean", "robot")]
        names = list(rows[0]["methods"])
        if not fams:  # only clean and robot were run: no sweep to plot
            continue
        cols = 4
        nrow = math.ceil(len(fams) / cols)
        fig, axes = plt.subplots(nrow, cols, figsize=(4 * cols, 3.2 * nrow), squeeze=False)
        clean = rows[0]
        for ax, fam in zip(axes.ravel(), fams):
            sel = [clean] + [r for r in rows if r["family"] == fam]
            for k, m in enumerate(names):
                key = "subbin" if "subbin" in clean["methods"][m] else "eq7"
                ax.plot(
                    range(len(sel)),
                    [max(r["methods"][m][key]["E_pi"], 1e-6) for r in sel],
                    marker="o",
                    markersize=3,
                    color=plt.cm.tab20(k % 20),
                    linestyle="-" if key == "subbin" else "--",
                    label=m,
                )
            ax.set_xticks(
                range(len(sel)), ["none"] + [r["level"] for r in sel[1:]], rotation=25, fontsize=7, ha="right"
            )
            ax.set_yscale("log")
            ax.set_title(fam)
            ax.set_ylabel("E_pi")
        for ax in axes.ravel()[len(fams) :]:
            ax.axis("off")
        fig.suptitle(f"{dname}: E_pi against perturbation magnitude (latent methods: sub-bin readout)")
        fig.tight_layout()
        handles, labels = axes[0, 0].get_legend_handles_labels()
        spare = axes.ravel()[len(fams) :]
        if len(spare):  # the legend in the empty panels (after the layout, so the panels keep their size)
            spare[0].legend(
                handles,
                labels,
                fontsize=7,
                loc="upper left",
                ncol=2 if len(spare) > 1 else 1,
                title="solid: learned (sub-bin); dashed: training-free",
                title_fontsize=7,
            )
        else:
            fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=4)
        fig.savefig(out / f"sensitivity_{dname}.png", dpi=90)
        plt.close(fig)
    if rocs:
        fig, ax = plt.subplots(figsize=(4.5, 4))
        for dname, (score, ok) in rocs.items():
            order = np.argsort(-score)
            tp = np.cumsum(ok[order]) / max(1, ok.sum())
            fp = np.cumsum(~ok[order]) / max(1, (~ok).sum())
            ax.plot(np.r_[0, fp], np.r_[0, tp], label=f"{dname} (AUROC {auroc(score, ok):.3f})")
        ax.plot([0, 1], [0, 1], "k:", lw=0.8)
        ax.set_xlabel("false positive rate")
        ax.set_ylabel("true positive rate ('within 10 deg')")
        ax.set_title("confidence ROC, robot level")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "confidence_roc.png", dpi=90)
        plt.close(fig)


def main_robustness(
    coil: str | None,
    poseset: str | None,
    models: dict[str, str],
    n_pairs: int,
    seed: int,
    families: list[str] | None,
    out: str,
    progress: bool = True,
    coil_objects: str | None = None,
    mask_rotations: int = 4,
    placement_search: int = 0,
    verify_candidates: int = 0,
    second_opinion: str = "",
) -> dict:
    datasets = {}
    if coil:
        datasets["coil20"] = coil
    if poseset:
        datasets["synth-n5"] = poseset
    if not datasets:
        raise CirclatError("give --coil and/or --poseset: the data to perturb.")
    res = run_robustness(
        datasets,
        models,
        n_pairs,
        seed,
        families,
        out=out,
        progress=progress,
        coil_objects=parse_objects(coil_objects),
        mask_rotations=mask_rotations,
        placement_search=placement_search,
        verify_candidates=verify_candidates,
        second_opinion=second_opinion,
    )
    print(markdown(res))
    print(f"wrote {out}/robustness.md, robustness.json, sensitivity_*.png, confidence_roc.png")
    return res
