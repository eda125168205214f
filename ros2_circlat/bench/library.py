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

"""``circlat library evaluate``: a scan library against the views it does not hold.

Every query (a view of a library object at a turntable pose between the scanned ones) is looked up
twice: with its object named (the angle: E_2pi, E_pi, median degrees against the scan's own angle)
and unnamed (identity: top-1 accuracy). ``perturb="robot"`` renders each query as the robustness
bench does (:data:`~ros2_circlat.data.perturb.ROBOT`: offset, scale, light, noise, an unseen
photograph behind it), the object's mask handed over as ``crop:=mask``/``depth`` would. Beside the
matcher: plain correlation (the whole frames, normalised, no mask) against the same scan.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tqdm import tqdm

from ..inverse import AMBIGUITY_MARGIN
from ..library import CROP, Library, ScanMatcher, ScanView, grey, wrap
from ..metrics import angle_error_summary, e_pi


def plain_rows(images: list[np.ndarray], size: int = CROP) -> np.ndarray:
    """Plain correlation's templates: each whole frame grey, resized, zero mean, unit norm (T, size^2)."""
    out = []
    for im in images:
        g = grey(im)
        h, w = g.shape
        s = min(h, w)
        g = g[(h - s) // 2 : (h - s) // 2 + s, (w - s) // 2 : (w - s) // 2 + s]
        g = cv2_resize(g, size).ravel()
        g = g - g.mean()
        out.append(g / (np.linalg.norm(g) + 1e-12))
    return np.stack(out).astype(np.float32)


def cv2_resize(g: np.ndarray, size: int) -> np.ndarray:
    import cv2

    return cv2.resize(g, (size, size), interpolation=cv2.INTER_AREA if g.shape[0] > size else cv2.INTER_LINEAR)


def robot_queries(views: list[ScanView], seed: int = 0, size: int = 128) -> list[ScanView]:
    """The queries at the robot level: each object cut out by its mask, placed on a frame with an
    offset, a scale, a gain and gamma, noise and one of the bench's test photographs behind it; the
    rendered mask goes with it."""
    from ..data.perturb import ROBOT
    from ..data.textures import texture_bank
    from ..imaging import crop_mask
    from ..library import dark_background_mask
    from .robustness import camera_frames

    bank = texture_bank("test")
    g = torch.Generator().manual_seed(seed)
    out: list[ScanView] = []
    for i in range(0, len(views), 64):
        chunk = views[i : i + 64]
        src, msk = [], []
        for v in chunk:
            im = v.image if v.image.ndim == 3 else np.repeat(v.image[:, :, None], 3, 2)
            m = (v.mask if v.mask is not None else dark_background_mask(im)).astype(np.float32)
            # the object alone (premultiplied) on a canvas twice its size: room for the offset
            src.append(cv2_resize(crop_mask(im, m, 2.0).astype(np.float32) / 255.0, 128))
            msk.append(cv2_resize(crop_mask(m, m, 2.0), 128))
        s_t = torch.from_numpy(np.stack(src)).permute(0, 3, 1, 2).float()
        m_t = torch.from_numpy(np.stack(msk))[:, None].float()
        frames, masks = camera_frames(s_t, m_t, torch.zeros(len(chunk)), ROBOT, size, g, bank, None)
        out.extend(ScanView(v.object, v.camera, v.angle, f, m) for v, f, m in zip(chunk, frames, masks))
    return out


def evaluate_library(
    library: Library,
    queries: list[ScanView],
    plain_templates: list[ScanView] | None = None,
    progress: bool = True,
    estimator=None,
) -> dict:
    """The matcher (and, given the library's own views, plain correlation: the best whole-frame template of
    the object, no interpolation) on every query -> results."""
    from ..metrics import auroc, coverage_errors

    m = ScanMatcher(library)
    margin = estimator.ambiguity_margin if estimator is not None else AMBIGUITY_MARGIN
    named, conf, unnamed, ms, flagged = [], [], [], [], []
    for q in tqdm(queries, desc="queries", disable=not progress):
        t0 = time.perf_counter()
        hit = m.match(q.image, q.mask)
        ms.append((time.perf_counter() - t0) * 1e3)
        unnamed.append(hit.object)
        if hit.object != q.object:
            hit = m.match(q.image, q.mask, q.object)
        named.append(hit.angle)
        conf.append(hit.confidence)
        flagged.append(hit.gap < margin)  # the node's `ambiguous`: another pose matches about as well
    truth, angle = np.array([q.angle for q in queries]), np.array(named)
    err = np.degrees(np.abs(wrap(angle - truth)))
    amb = np.array(flagged, bool)
    objs = np.array([q.object for q in queries])
    per_object = {o: float(e_pi(truth[objs == o], angle[objs == o]).mean()) for o in sorted(set(objs))}
    res = {
        "queries": len(queries),
        "library_views": len(library),
        "objects": len(library.names),
        "matcher": {
            **angle_error_summary(truth, angle),
            "identity_top1": float(np.mean([u == q.object for u, q in zip(unnamed, queries)])),
            "ms_per_query_median": float(np.median(ms)),
            "confidence_auroc_10deg": auroc(np.array(conf), err <= 10.0),
            "E_pi_most_confident_90": coverage_errors(truth, angle, np.array(conf), 0.9)["E_pi"],
            "flagged_ambiguous": float(amb.mean()),
            "E_pi_unflagged": float(e_pi(truth[~amb], angle[~amb]).mean()) if (~amb).any() else float("nan"),
            "beyond_10deg_unflagged": int(np.sum((err > 10.0) & ~amb)),
            "per_object_E_pi": per_object,
        },
    }
    if plain_templates is not None:
        P = plain_rows([v.image for v in plain_templates])
        S = plain_rows([q.image for q in queries]) @ P.T
        objs = np.array([v.object for v in plain_templates])
        angs = np.array([v.angle for v in plain_templates])
        ang, ids = [], []
        for i, q in enumerate(queries):
            ids.append(objs[np.argmax(S[i])])
            own = np.flatnonzero(objs == q.object)
            ang.append(angs[own[np.argmax(S[i, own])]])
        res["plain_correlation"] = {
            **angle_error_summary(truth, np.array(ang)),
            "identity_top1": float(np.mean([u == q.object for u, q in zip(ids, queries)])),
        }
    if estimator is not None:
        res.update(learned_rows(library, queries, estimator))
    return res


def learned_rows(library: Library, queries: list[ScanView], estimator) -> dict:
    """The learned peers on the same queries: the encoder's latent as the matcher (the stored view
    whose latent is nearest, by cosine) and eq. 7 between the object's pose-0 view and the query (the
    unseen-object use of the model, as a pose library reads a view)."""
    from ..inverse import inverse_estimate
    from ..library import encode_views

    zq = encode_views(estimator, [q.image for q in queries])
    zl = library.latents
    unit = lambda z: z / (np.linalg.norm(z, axis=1, keepdims=True) + 1e-12)  # noqa: E731
    S = unit(zq) @ unit(zl).T
    obj = library.object_index
    truth = np.array([q.angle for q in queries])
    ang, ids, eq7 = [], [], []
    for i, q in enumerate(queries):
        k = library.names.index(q.object)
        own = np.flatnonzero(obj == k)
        ang.append(library.angle[own[np.argmax(S[i, own])]])
        ids.append(library.names[int(obj[np.argmax(S[i])])] == q.object)
        eq7.append(library.default_latent(q.object))
    res = inverse_estimate(np.stack(eq7), zq, ambiguity_margin=estimator.ambiguity_margin)
    return {
        "learned_latent": {**angle_error_summary(truth, np.array(ang)), "identity_top1": float(np.mean(ids))},
        "eq7_from_pose0": angle_error_summary(truth, np.asarray(res.yaw)),
    }


def print_results(res: dict) -> None:
    print(f"{res['queries']} queries against {res['library_views']} stored views of {res['objects']} objects")
    for name in ("matcher", "plain_correlation", "learned_latent", "eq7_from_pose0"):
        if name in res:
            r = res[name]
            ms = f", {r['ms_per_query_median']:.2f} ms a query" if "ms_per_query_median" in r else ""
            print(
                f"  {name:18s} E_2pi {r['E_2pi']:.4f}  E_pi {r['E_pi']:.4f}  median {r['median_deg']:.2f} deg  "
                + (f"identity {100 * r['identity_top1']:.1f} %" if "identity_top1" in r else "")
                + ms
            )
            if "confidence_auroc_10deg" in r:
                print(
                    f"  {'':18s} confidence AUROC (within 10 deg) {r['confidence_auroc_10deg']:.3f}, "
                    f"the most confident 90 %: E_pi {r['E_pi_most_confident_90']:.4f}"
                )
            if "flagged_ambiguous" in r:
                worst = sorted(r["per_object_E_pi"].items(), key=lambda kv: -kv[1])[:3]
                print(
                    f"  {'':18s} flagged ambiguous {100 * r['flagged_ambiguous']:.1f} %, unflagged: E_pi "
                    f"{r['E_pi_unflagged']:.4f}, {r['beyond_10deg_unflagged']} beyond 10 deg; worst objects "
                    + ", ".join(f"{k} {v:.3f}" for k, v in worst)
                )
