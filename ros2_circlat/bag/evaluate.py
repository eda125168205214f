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

from ..errors import CirclatError
from ..metrics import angle_error_summary
from ..pipeline import BlankView, CropError, PairPipeline, Settings, ViewInput
from ..resources import GRABCUT_SEED_MODEL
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
    settings = Settings(
        model_path=str(checkpoint),
        crop=crop,
        accuracy=accuracy,
        min_level_range=min_level_range,
        peer_check=peer_check,
        grabcut_seed=grabcut_seed,
        second_opinion=second_opinion,
    )
    pipe = PairPipeline(settings)
    path = "accurate" if pipe.accurate is not None else "fast"
    truth, yaw, amb, conf = [], [], [], []
    buf: list = []
    no_object = blank = 0

    def flush():
        got = pipe.estimate([v[0] for _, v in buf], [v[1] for _, v in buf], crop, path=path)
        for (t, _), a in zip(buf, got):
            truth.append(t.yaw)
            yaw.append(a.yaw_image)
            conf.append(a.confidence)
            amb.append(a.ambiguous)
        buf.clear()

    for tr in iter_triples(bag, depth=crop == "depth", convention=truth_convention, **topics):
        if tr.yaw is None:
            raise CirclatError(f"bag {bag} has no ground-truth topic; bag evaluate needs one.")
        try:
            v = (
                pipe.view(ViewInput(tr.reference, depth=tr.reference_depth), crop),
                pipe.view(ViewInput(tr.current, depth=tr.current_depth), crop),
            )
        except BlankView:
            blank += 1
            continue
        except CropError:  # no depth plane, an empty mask: the node drops this pair and counts it
            no_object += 1
            continue
        buf.append((tr, v))
        if len(buf) == batch:
            flush()
    if buf:
        flush()
    pipe.close()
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
        second_opinion=pipe.settings.second_opinion,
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
