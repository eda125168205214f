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

"""``circlat bag evaluate``: the estimator straight over a bag's pairs (no DDS), against its truth."""

from __future__ import annotations

import numpy as np

from ..accuracy import ACCURATE_SETTINGS, runs_accurate_path
from ..angles import angle_error_summary
from ..checkpoint import read_checkpoint
from ..classical import PeerView
from ..classical import peer_check as check_peers
from ..depth import object_from_depth
from ..errors import CirclatError
from ..estimator import Estimator
from ..estimator import grabcut_seed as grabcut_seed_head
from ..grabcut import find_object
from ..imaging import crop_mask, crop_silhouette, level_range
from ..resources import GRABCUT_SEED_MODEL, second_opinion_for
from .read import iter_triples


def evaluate_bag(
    bag,
    checkpoint,
    batch: int = 32,
    crop: str = "none",
    truth_convention: str | None = None,
    accuracy: str = "auto",
    min_level_range: int = 12,
    peer_check: bool = True,
    grabcut_seed: str = GRABCUT_SEED_MODEL,
    second_opinion: str = "auto",
    **topics,
) -> dict:
    """``crop``: none (the frames as they are), depth (each view cut out by its aligned depth image, as
    the node's ``crop:=depth``) or grabcut (each view cut out by GrabCut seeded by the mask head of
    ``grabcut_seed``, as the node's ``crop:=grabcut`` without an ROI);
    a pair in which either gives no object is left out, as the node drops it, and counted in
    ``pairs_without_object``. ``peer_check``: the node's parameter, with a crop
    (:func:`..classical.peer_check`: the confidence reweighed, the peers' vote).
    ``truth_convention``: see :func:`.read.iter_triples`. ``grabcut_seed``: the node's parameter
    (:func:`~..estimator.grabcut_seed`); ``second_opinion``: the node's parameter
    (:func:`~..resources.second_opinion_for`: ``auto`` is the table-top model beside the default).
    ``accuracy``: the node's parameter (:mod:`..accuracy`); offline no frame period limits the time a
    pair may take, so ``auto`` runs the accurate path where the model has one, as the node does for a
    replay whose pairs leave time for it. A pair with a blank view (levels spanning less than
    ``min_level_range``, the node's parameter) is left out, as the node drops it, and counted in
    ``pairs_blank``."""
    if crop not in ("none", "depth", "grabcut"):
        raise CirclatError(f"crop={crop!r}; use none, depth or grabcut.")
    preset = (read_checkpoint(checkpoint).get("model_config") or {}).get("preset")
    path = "accurate" if runs_accurate_path(accuracy, preset, checkpoint) else "fast"
    second = second_opinion_for(second_opinion, checkpoint) or None
    est = Estimator(checkpoint, second_opinion=second, **(ACCURATE_SETTINGS if path == "accurate" else {}))
    head = grabcut_seed_head(grabcut_seed, est) if crop == "grabcut" else None  # as the node's grabcut_seed
    truth, yaw, amb, conf = [], [], [], []
    buf: list = []
    no_object = blank = 0

    def view(img, depth):
        """One view as the node crops it -> (crop, what its peer check needs beside it)."""
        if crop == "none":
            return img, None
        if crop == "depth":
            mask, height = object_from_depth(depth)
            return crop_mask(img, mask), PeerView(crop_mask(height, mask))
        mask = find_object(img, probability=head)
        return crop_mask(img, mask), PeerView(crop_silhouette(mask), float((mask > 0).mean()))

    def views(t):
        (ref, ref_aux), (cur, cur_aux) = view(t.reference, t.reference_depth), view(t.current, t.current_depth)
        return ref, cur, (ref_aux, cur_aux)

    def flush():
        res = est.estimate([v[0] for _, v in buf], [v[1] for _, v in buf])
        for (t, (ref, cur, aux)), y, c in zip(buf, res.yaw, res.confidence):
            if crop != "none" and peer_check:
                pc = check_peers(float(y), crop, ref, cur, aux)
                y, c = pc.yaw, c * pc.factor
            truth.append(t.yaw)
            yaw.append(float(y))
            conf.append(float(c))
        amb.extend(res.ambiguous)
        buf.clear()

    for tr in iter_triples(bag, depth=crop == "depth", convention=truth_convention, **topics):
        if tr.yaw is None:
            raise CirclatError(f"bag {bag} has no ground-truth topic; bag evaluate needs one.")
        try:
            v = views(tr)
        except CirclatError:  # DepthError, an empty mask: the node would drop this pair and count it
            no_object += 1
            continue
        if min(level_range(v[0]), level_range(v[1])) < min_level_range:
            blank += 1
            continue
        buf.append((tr, v))
        if len(buf) == batch:
            flush()
    if buf:
        flush()
    if not truth:
        raise CirclatError(f"bag {bag} holds no complete pairs.")
    s: dict = dict(angle_error_summary(np.array(truth), np.array(yaw), amb))
    s.update(
        ambiguous_rate=float(np.mean(amb)),
        mean_confidence=float(np.mean(conf)),
        bag=str(bag),
        checkpoint=str(checkpoint),
        crop=crop,
        peer_check=bool(peer_check and crop != "none"),
        accuracy=accuracy,
        path=path,
        pairs_without_object=no_object,
        pairs_blank=blank,
        second_opinion=second or "",
    )
    return s


def format_summary(s: dict) -> str:
    keys = [
        ("n", "pairs"),
        ("E_2pi", "E_2pi"),
        ("E_pi", "E_pi"),
        ("median_deg", "median deg"),
        ("within_5", "<=5 deg"),
        ("flip_rate", "flip rate"),
        ("unflagged_flips", "flips not flagged ambiguous"),
        ("ambiguous_rate", "ambiguous"),
    ]
    head = "| " + " | ".join(h for _, h in keys) + " |"
    row = "| " + " | ".join(str(s[k]) if isinstance(s[k], int) else f"{s[k]:.4f}" for k, _ in keys) + " |"
    return "\n".join([head, "|" + "---|" * len(keys), row])
