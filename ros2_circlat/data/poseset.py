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

"""A processed dataset: objects x poses images of one camera, evenly spaced about one axis.

On disk (written atomically by :meth:`PoseSet.save`)::

    DST/manifest.yaml            name, poses, step_deg, size, channels, objects, folds, source
    DST/images/<object>/<p>.png  pose p = rotation by p * step_deg from the canonical pose

In memory it is one uint8 array (objects, poses, h, w, c). ``folds`` is a list of test-object
lists: a k-fold split has k entries, a single train/test split has one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from ..atomic import atomic_dir
from ..errors import CirclatError

FORMAT = "ros2_circlat/poseset-1"


@dataclass
class PoseSet:
    images: np.ndarray  # (objects, poses, h, w, c) uint8
    objects: list[str]
    name: str = "poseset"
    folds: list[list[str]] = field(default_factory=list)
    meta: dict = field(default_factory=dict)  # camera, source, step_deg, ...

    def __post_init__(self):
        if self.images.ndim != 5 or self.images.dtype != np.uint8:
            raise CirclatError(
                f"pose set {self.name!r} needs uint8 images (objects, poses, h, w, c), "
                f"got {self.images.dtype} {self.images.shape}."
            )
        if len(self.objects) != self.images.shape[0]:
            raise CirclatError(f"pose set {self.name!r}: {len(self.objects)} names for {self.images.shape[0]} objects.")

    @property
    def n_poses(self) -> int:
        return self.images.shape[1]

    @property
    def size(self) -> int:
        return self.images.shape[2]

    @property
    def channels(self) -> int:
        return self.images.shape[4]

    def object_indices(self, names) -> np.ndarray:
        idx = {n: i for i, n in enumerate(self.objects)}
        missing = [n for n in names if n not in idx]
        if missing:
            raise CirclatError(f"objects {missing} are not in pose set {self.name!r} (has {self.objects[:8]}...).")
        return np.array([idx[n] for n in names], dtype=np.int64)

    def split(self, fold: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(train object indices, test object indices) of fold ``fold``; test objects are never trained on."""
        if not self.folds:
            raise CirclatError(f"pose set {self.name!r} has no folds; rebuild it or call make_folds().")
        if not 0 <= fold < len(self.folds):
            raise CirclatError(f"fold {fold} is out of range; pose set {self.name!r} has {len(self.folds)} fold(s).")
        test = self.object_indices(self.folds[fold])
        train = np.array([i for i in range(len(self.objects)) if i not in set(test.tolist())], dtype=np.int64)
        return train, test

    def resized(self, size: int, channels: int | None = None) -> PoseSet:
        """Resize every image to (size, size) and convert channels (RGB <-> grey) if asked."""
        channels = channels or self.channels
        if size == self.size and channels == self.channels:
            return self
        o, p = self.images.shape[:2]
        flat = self.images.reshape(o * p, *self.images.shape[2:])
        out = np.empty((o * p, size, size, channels), np.uint8)
        from ..preprocess import resize_square, with_channels

        for i, im in enumerate(flat):
            out[i] = resize_square(with_channels(im, channels), size)
        return PoseSet(
            out.reshape(o, p, size, size, channels), list(self.objects), self.name, self.folds, dict(self.meta)
        )

    def save(self, dst, overwrite: bool = False) -> Path:
        dst = Path(dst)
        with atomic_dir(dst, overwrite=overwrite) as tmp:
            for oi, obj in enumerate(self.objects):
                d = tmp / "images" / obj
                d.mkdir(parents=True)
                for p in range(self.n_poses):
                    im = self.images[oi, p]
                    im = im[:, :, 0] if im.shape[2] == 1 else cv2.cvtColor(im, cv2.COLOR_RGB2BGR)
                    cv2.imwrite(str(d / f"{p:03d}.png"), im)
            manifest = {
                "format": FORMAT,
                "name": self.name,
                "poses": self.n_poses,
                "step_deg": 360.0 / self.n_poses,
                "size": self.size,
                "channels": self.channels,
                "objects": list(self.objects),
                "folds": [list(f) for f in self.folds],
                "meta": self.meta,
            }
            (tmp / "manifest.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))
        return dst


def make_folds(objects: list[str], k: int, seed: int = 0, n_test: int | None = None) -> list[list[str]]:
    """Object-wise folds. k > 1: k disjoint test sets covering all objects (k-fold, the paper's
    COIL-proc protocol). k == 1: one seeded test set of ``n_test`` objects (APC-proc: 7 of 27)."""
    rng = np.random.default_rng(seed)
    order = [objects[i] for i in rng.permutation(len(objects))]
    if k <= 1:
        n_test = n_test if n_test is not None else max(1, round(len(objects) * 7 / 27))
        if not 0 < n_test < len(objects):
            raise CirclatError(f"cannot hold out {n_test} test objects of {len(objects)}.")
        return [sorted(order[:n_test])]
    if k > len(objects):
        raise CirclatError(f"cannot make {k} folds from {len(objects)} objects.")
    return [sorted(order[i::k]) for i in range(k)]


def load_poseset(src) -> PoseSet:
    """Read a pose set written by :meth:`PoseSet.save` (every error names the file)."""
    src = Path(src)
    man_path = src / "manifest.yaml"
    if not man_path.is_file():
        raise CirclatError(
            f"{src} is not a processed dataset: {man_path.name} is missing "
            f"(build one with `circlat data coil-proc|apc-proc|procedural`)."
        )
    try:
        man = yaml.safe_load(man_path.read_text())
    except yaml.YAMLError as e:
        raise CirclatError(f"{man_path} is not valid YAML: {e}") from None
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise CirclatError(f"{man_path} is not a ros2_circlat pose-set manifest (format {FORMAT!r}).")
    P, size, ch = int(man["poses"]), int(man["size"]), int(man["channels"])
    objects = list(man["objects"])
    images = np.empty((len(objects), P, size, size, ch), np.uint8)
    flag = cv2.IMREAD_GRAYSCALE if ch == 1 else cv2.IMREAD_COLOR
    for oi, obj in enumerate(objects):
        for p in range(P):
            f = src / "images" / obj / f"{p:03d}.png"
            im = cv2.imread(str(f), flag)
            if im is None:
                raise CirclatError(f"{f} is missing or not a readable image.")
            if im.shape[:2] != (size, size):
                raise CirclatError(f"{f} is {im.shape[1]}x{im.shape[0]}, the manifest says {size}x{size}.")
            images[oi, p] = im[:, :, None] if ch == 1 else cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
    return PoseSet(
        images, objects, man.get("name", src.name), [list(f) for f in man.get("folds", [])], man.get("meta") or {}
    )


def degenerate_objects(
    ps: PoseSet, threshold: int = 12, min_area: float = 0.005, min_share: float = 0.5, every: int = 10
) -> dict[str, str]:
    """Objects whose renders carry no usable shape, {name: reason}: in some pose (every ``every``-th
    checked) the foreground (any channel above ``threshold`` on the black background) covers less
    than ``min_area`` of the frame (an empty or vanishing render), or its largest connected part holds
    less than ``min_share`` of it (a point-sprite or broken mesh that renders as scattered dots).
    No rotation can be read off such a view, by this model or any other."""
    out = {}
    frame = ps.size * ps.size
    for oi, name in enumerate(ps.objects):
        for p in range(0, ps.n_poses, every):
            fg = (ps.images[oi, p].max(axis=2) > threshold).astype(np.uint8)
            area = int(fg.sum())
            if area < min_area * frame:
                out[name] = f"pose {p}: foreground {area} px, under {min_area:.1%} of the frame"
                break
            _n, _, stats, _ = cv2.connectedComponentsWithStats(fg)
            share = stats[1:, cv2.CC_STAT_AREA].max() / area
            if share < min_share:
                out[name] = f"pose {p}: largest connected part {share:.0%} of the foreground (scattered dots)"
                break
    return out


class PairSampler:
    """Training/evaluation pairs (x_p, r) -> (x_p, x_(p+r)) of section 6.1.

    ``every_rot`` is the paper's subsampling: for each pose p, r spans [0, R) in steps of
    ``every_rot`` (4 on COIL-proc, 2 on APC-proc).
    """

    def __init__(self, ps: PoseSet, objects: np.ndarray, every_rot: int = 1, seed: int = 0):
        if every_rot < 1 or every_rot >= ps.n_poses:
            raise CirclatError(f"every_rot={every_rot} must be in [1, {ps.n_poses}).")
        self.ps, self.objects, self.every_rot = ps, np.asarray(objects), every_rot
        self.shifts = np.arange(0, ps.n_poses, every_rot)
        self.rng = np.random.default_rng(seed)

    def __len__(self):
        return len(self.objects) * self.ps.n_poses * len(self.shifts)

    def sample(self, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A random batch: (x (b,h,w,c), x_rot (b,h,w,c), r (b,)) uint8, uint8, int64."""
        o = self.objects[self.rng.integers(len(self.objects), size=b)]
        p = self.rng.integers(self.ps.n_poses, size=b)
        r = self.shifts[self.rng.integers(len(self.shifts), size=b)]
        return self.ps.images[o, p], self.ps.images[o, (p + r) % self.ps.n_poses], r

    def all_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every (object, pose, shift) triple, as three int arrays."""
        o, p, r = np.meshgrid(self.objects, np.arange(self.ps.n_poses), self.shifts, indexing="ij")
        return o.ravel(), p.ravel(), r.ravel()
