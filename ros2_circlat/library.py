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

"""Known objects (section 4's single-image use): a library of each object's stored views.

Two kinds of library, one file format (a ``.npz``, saved atomically, self-describing):

* a **pose library**: one default-pose view per object. The inverse network compares the current
  image's latent with the object's (eq. 7) and gives the in-plane turn from the default pose.
* a **scan library**: an object's turntable scan (e.g. every 10 degrees, from one or more cameras).
  A current view from any of those cameras is looked up among the scanned views: its angle relative to
  the scan's pose 0, interpolated between neighbouring scanned poses, and, when the object is not
  named, which object it is. This is what reads side views, where the turn is out of the image
  plane and eq. 7 between two views is at chance for objects the model never saw.

The scan matcher (:class:`ScanMatcher`) compares normalised object crops: the object's mask (given,
or found on a dark background) fixes the crop's centre and size (offset and scale drop out); inside the
mask the grey levels are normalised by their mean and spread (gain and contrast drop out) and the
background is erased. The score of a stored view is the normalised cross-correlation of the two
crops' appearance plus that of their silhouettes (:data:`SILHOUETTE_WEIGHT`); all stored views are
scored by one matrix product. Every stored view also keeps the encoder's latent, so that a library
is tied to the model it was built with (a library from another model is refused).
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .atomic import atomic_file
from .errors import CirclatError
from .imaging import object_mask

VERSION = 2
CROP = 48  # side of the matcher's normalised crops, pixels
CROP_SCALE = 1.4  # crop side / the mask's longer bounding-box side
SILHOUETTE_WEIGHT = 1.0  # the silhouette's share of the score beside the appearance
CONFIDENCE_SCALE = 0.1  # score gap over the best rival pose that gives confidence 1
BLACK_THRESHOLD = 12  # grey level above which a pixel of a dark-background view is the object


def model_fingerprint(checkpoint) -> str:
    """The identity of a checkpoint file: the first 16 hex digits of its SHA-256."""
    from .checkpoint import checkpoint_file

    h = hashlib.sha256()
    with open(checkpoint_file(checkpoint), "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------- views -> crops
def dark_background_mask(img: np.ndarray, threshold: int = BLACK_THRESHOLD) -> np.ndarray:
    """The object of a view on a black or erased background (COIL, ``crop:=mask``/``depth`` crops):
    pixels above ``threshold``, closed, holes filled, the parts of at least 0.2 % of the frame. (h, w) bool."""
    return object_mask(img, threshold).astype(bool)


def grey(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.ndim == 2:
        return img.astype(np.float32)
    if img.shape[2] == 1:
        return img[:, :, 0].astype(np.float32)
    return cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_RGB2GRAY).astype(np.float32)


def normalised_crop(img: np.ndarray, mask: np.ndarray | None = None, size: int = CROP) -> tuple[np.ndarray, np.ndarray]:
    """One view -> (appearance, silhouette), each (size, size) float32 with zero mean and unit norm.

    The crop is a square about the mask's bounding-box centre, ``CROP_SCALE`` times its longer side,
    resampled at sub-pixel precision (an affine warp of the image blurred to the crop's scale); the
    appearance is the grey image inside the mask, minus its mean there, over its spread, zero
    outside; the silhouette is the mask minus its mean. ``mask`` None: :func:`dark_background_mask`.
    Raises CirclatError when there is no object."""
    g = grey(img)
    m = dark_background_mask(img) if mask is None else np.asarray(mask)
    if m.ndim == 3:
        m = m[:, :, 0]
    m = m > 0
    if m.shape != g.shape:
        raise CirclatError(f"mask is {m.shape[1]}x{m.shape[0]}, the image {g.shape[1]}x{g.shape[0]}.")
    ys, xs = np.nonzero(m)
    if len(xs) < 4:
        raise CirclatError("no object in the view: its mask is empty.")
    side = CROP_SCALE * max(xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2  # the bounding box's centre
    k = side / size  # image pixels per crop pixel
    # the masked grey and the mask resampled together: the first over the second is the object's own
    # mean grey in every crop pixel, whatever the background was
    sigma = 0.5 * (k - 1)  # anti-aliasing before a reduction
    # only the square (and the blur's reach) is resampled: a large frame costs no more than a small one
    r = side / 2 + 3 * max(sigma, 0.0) + 2
    x0, y0 = max(0, int(cx - r)), max(0, int(cy - r))
    x1, y1 = min(g.shape[1], int(math.ceil(cx + r)) + 1), min(g.shape[0], int(math.ceil(cy + r)) + 1)
    gm: np.ndarray = (g[y0:y1, x0:x1] * m[y0:y1, x0:x1]).astype(np.float32)
    mf: np.ndarray = m[y0:y1, x0:x1].astype(np.float32)
    cx, cy = cx - x0, cy - y0
    if sigma > 0.05:
        gm = np.asarray(cv2.GaussianBlur(gm, (0, 0), sigma))
        mf = np.asarray(cv2.GaussianBlur(mf, (0, 0), sigma))
    # crop pixel (u, v) samples the image at (cx + (u + 0.5 - size / 2) k - 0.5, likewise for y)
    M = np.array([[k, 0, cx + (0.5 - size / 2) * k - 0.5], [0, k, cy + (0.5 - size / 2) * k - 0.5]], np.float32)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    a = cv2.warpAffine(gm, M, (size, size), flags=flags, borderMode=cv2.BORDER_CONSTANT)
    w = cv2.warpAffine(mf, M, (size, size), flags=flags, borderMode=cv2.BORDER_CONSTANT)
    inside = w > 0.5
    if inside.sum() < 4:
        raise CirclatError("no object in the view: its mask is too small to compare.")
    app = np.where(inside, a / np.maximum(w, 1e-6), 0.0).astype(np.float32)
    vals = app[inside]
    app = np.where(inside, (app - vals.mean()) / (vals.std() + 1e-3), 0.0)
    sil = w - w.mean()
    return _unit(app), _unit(sil)


def _unit(x: np.ndarray) -> np.ndarray:
    x = x.astype(np.float32)
    return x / (float(np.linalg.norm(x)) + 1e-12)


# --------------------------------------------------------------------------- the library
@dataclass
class Library:
    """Stored views of known objects: T views, each of object ``names[object_index[t]]`` at
    turntable angle ``angle[t]`` (radians from the object's pose 0) seen by ``camera[t]``.

    ``latents`` (T, R): the encoder's latent of every view (eq. 7's input). ``appearance`` and
    ``silhouette`` (T, CROP, CROP): the scan matcher's crops (:func:`normalised_crop`); None in a pose
    library. ``model``: the fingerprint of the checkpoint that encoded it ("" when unknown)."""

    names: list[str]
    R: int
    latents: np.ndarray
    object_index: np.ndarray
    angle: np.ndarray
    camera: list[str]
    appearance: np.ndarray | None = None
    silhouette: np.ndarray | None = None
    model: str = ""
    source: str = ""
    step_deg: float = 0.0
    version: int = VERSION
    _features: np.ndarray | None = field(default=None, repr=False)

    @property
    def is_scan(self) -> bool:
        """A scan library (several views of an object, crops to match); else a pose library."""
        return self.appearance is not None

    def __len__(self) -> int:
        return len(self.object_index)

    def default_latent(self, name: str) -> np.ndarray:
        """The latent of the object's pose-0 view (of the first camera): what eq. 7 compares in a pose library."""
        if name not in self.names:
            raise CirclatError(f"object {name!r} is not in the library; it has {', '.join(self.names[:8])}.")
        k = self.names.index(name)
        idx = np.flatnonzero(self.object_index == k)
        best = idx[np.argmin(np.abs(wrap(self.angle[idx])))]
        return self.latents[best]

    def features(self) -> np.ndarray:
        """(T, 2 CROP^2): each view's appearance and weighted silhouette, the rows the matcher scores."""
        if self._features is None:
            if self.appearance is None or self.silhouette is None:
                raise CirclatError("this is a pose library (one view per object): it has no scans to match.")
            self._features = feature_rows(self.appearance, self.silhouette)
        return self._features


def feature_rows(appearance: np.ndarray, silhouette: np.ndarray) -> np.ndarray:
    n = len(appearance)
    f = np.concatenate([appearance.reshape(n, -1), SILHOUETTE_WEIGHT * silhouette.reshape(n, -1)], 1)
    return (f / (1 + SILHOUETTE_WEIGHT)).astype(np.float32)


def wrap(a) -> np.ndarray:
    return (np.asarray(a, dtype=np.float64) + math.pi) % (2 * math.pi) - math.pi


@dataclass
class ScanView:
    """One stored or query view: the object, the camera, the turntable angle (radians), the image
    (uint8, grey or RGB) and its mask (bool, or None: a dark background)."""

    object: str
    camera: str
    angle: float
    image: np.ndarray
    mask: np.ndarray | None = None


def build_library(estimator, images: dict[str, np.ndarray], model: str = "") -> Library:
    """A pose library: one default-pose image per object."""
    names = sorted(images)
    z = encode_views(estimator, [images[n] for n in names])
    n = len(names)
    return Library(names, estimator.R, z, np.arange(n), np.zeros(n), [""] * n, model=model)


def encode_views(estimator, images: list[np.ndarray], batch: int = 64) -> np.ndarray:
    out = []
    for i in range(0, len(images), batch):
        z = estimator.encode(images[i : i + batch])
        out.append(z[:, 0] if z.ndim == 3 else z)  # a placement search: each view's own placement
    return np.concatenate(out).astype(np.float32)


def build_scan_library(
    estimator, views: list[ScanView], model: str = "", source: str = "", step_deg: float = 0.0, progress: bool = True
) -> Library:
    """A scan library from stored views (:func:`~.data.scans.read_scan_views`): every view's latent and crops."""
    from tqdm import tqdm

    if not views:
        raise CirclatError("no views to build a library from.")
    names = sorted({v.object for v in views})
    app, sil = [], []
    for v in tqdm(views, desc="library", disable=not progress):
        try:
            a, s = normalised_crop(v.image, v.mask)
        except CirclatError as e:
            raise CirclatError(f"{v.object} {v.camera} at {math.degrees(v.angle):.0f} deg: {e}") from None
        app.append(a)
        sil.append(s)
    z = (
        encode_views(estimator, [v.image for v in views])
        if estimator is not None
        else np.zeros((len(views), 0), np.float32)
    )
    return Library(
        names,
        estimator.R if estimator is not None else 0,
        z,
        np.array([names.index(v.object) for v in views]),
        np.array([v.angle for v in views], np.float64),
        [v.camera for v in views],
        np.stack(app),
        np.stack(sil),
        model=model,
        source=source,
        step_deg=step_deg,
    )


@dataclass
class Match:
    """A view looked up in a scan library: the object (and its score, and the margin over the best
    other object), the camera whose scan matched, the turntable angle from the object's pose 0
    (radians, interpolated between the neighbouring scanned views) and a confidence in [0, 1]."""

    object: str
    angle: float
    score: float
    margin: float
    camera: str
    confidence: float
    gap: float = 1.0  # the peak's score minus the best view of the scan 45 degrees or more away


class ScanMatcher:
    """Looks views up in a scan library (the module's docstring says how)."""

    def __init__(self, library: Library):
        if not library.is_scan:
            raise CirclatError("a pose library (one view per object) cannot be matched; build a scan library.")
        self.lib = library
        F = library.features()
        self.F = F / (np.linalg.norm(F, axis=1, keepdims=True) + 1e-12)
        self.views_of = [np.flatnonzero(library.object_index == k) for k in range(len(library.names))]
        self.groups: dict[tuple[int, str], np.ndarray] = {}
        for k, idx in enumerate(self.views_of):
            for cam in sorted({library.camera[t] for t in idx}):
                own = np.array([t for t in idx if library.camera[t] == cam])
                self.groups[(k, cam)] = own[np.argsort(library.angle[own])]

    def query_row(self, img: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """The view's feature row (:func:`normalised_crop`, weighted as the stored rows), unit norm."""
        a, s = normalised_crop(img, mask)
        q = feature_rows(a[None], s[None])[0]
        return q / (float(np.linalg.norm(q)) + 1e-12)

    def match(self, img: np.ndarray, mask: np.ndarray | None = None, object_id: str | None = None) -> Match:
        """The view's object (``object_id``, or the best-scoring one), its angle and confidence."""
        q = self.query_row(img, mask)
        return self.read(self.F @ q, q, object_id)

    def read(self, sc: np.ndarray, q: np.ndarray, object_id: str | None = None) -> Match:
        """The match from the query's row ``q`` and every stored view's score against it, ``sc``
        (T,): the cosine of their feature rows, in [-1, 1]."""
        lib = self.lib
        per_object = np.array([sc[idx].max() for idx in self.views_of])
        if object_id:
            if object_id not in lib.names:
                raise CirclatError(f"object_id {object_id!r} is not in the library.")
            k = lib.names.index(object_id)
        else:
            k = int(np.argmax(per_object))
        others = np.delete(per_object, k)
        margin = float(per_object[k] - others.max()) if len(others) else float(per_object[k])
        own = self.views_of[k]
        t = int(own[np.argmax(sc[own])])
        cam = lib.camera[t]
        idx = self.groups[(k, cam)]
        s = sc[idx]
        i = int(np.flatnonzero(idx == t)[0])
        angle = self._blend(idx, s, i, q)
        # the confidence: how far the peak stands over the best view of this scan 45 degrees or more
        # away (a turn-symmetric object has a rival peak there and a confidence near 0)
        far = np.abs(wrap(lib.angle[idx] - lib.angle[t])) > math.radians(45)
        rival = float(s[far].max()) if far.any() else -1.0
        confidence = float(np.clip((s[i] - rival) / CONFIDENCE_SCALE, 0.0, 1.0))
        return Match(lib.names[k], angle, float(s[i]), margin, cam, confidence, float(s[i] - rival))

    def _blend(self, idx: np.ndarray, s: np.ndarray, i: int, q: np.ndarray) -> float:
        """The query as the best blend of the best stored view and one of its two neighbours in angle:
        the weight w in [0, 1] that maximises cos(q, (1 - w) f_i + w f_j) (closed form), on the side
        that fits better, read as the angle w of the way to the neighbour."""
        ang = self.lib.angle[idx]
        n = len(idx)
        if n < 3:
            return float(wrap(ang[i]))
        best_c, best_d = s[i], 0.0
        u = self.F[idx[i]]
        for j in ((i - 1) % n, (i + 1) % n):
            gap = float(wrap(ang[j] - ang[i]))
            if abs(gap) > math.radians(90):  # a sparse scan: no neighbour to blend with
                continue
            w, c = blend_weight(q, u, self.F[idx[j]])
            if c > best_c:
                best_c, best_d = c, w * gap
        return float(wrap(ang[i] + best_d))


def blend_weight(q: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """The w in [0, 1] that maximises cos(q, (1 - w) u + w v), and that cosine.

    With d = v - u, the cosine's derivative in w vanishes at w = (q.u u.d - q.d u.u) / (q.d u.d - q.u d.d)."""
    d = v - u
    qu, qd, uu, ud, dd = float(q @ u), float(q @ d), float(u @ u), float(u @ d), float(d @ d)
    den = qd * ud - qu * dd
    w = float(np.clip((qu * ud - qd * uu) / den, 0.0, 1.0)) if abs(den) > 1e-12 else 0.0
    b = u + w * d
    return w, float(q @ b) / (float(np.linalg.norm(b)) + 1e-12)


# --------------------------------------------------------------------------- files
def save_library(lib: Library, path) -> None:
    arrays = {
        "version": np.array(VERSION),
        "names": np.array(lib.names),
        "R": np.array(lib.R),
        "latents": lib.latents.astype(np.float32),
        "object_index": lib.object_index.astype(np.int32),
        "angle": lib.angle.astype(np.float64),
        "camera": np.array(lib.camera),
        "model": np.array(lib.model),
        "source": np.array(lib.source),
        "step_deg": np.array(float(lib.step_deg)),
    }
    if lib.is_scan:
        assert lib.appearance is not None and lib.silhouette is not None
        arrays["appearance"] = lib.appearance.astype(np.float16)
        arrays["silhouette"] = lib.silhouette.astype(np.float16)
    buf = io.BytesIO()
    np.savez_compressed(buf, allow_pickle=False, **arrays)
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def load_library(path, R: int | None = None, model: str | None = None) -> Library:
    """Read a library file; with ``R`` / ``model``, refuse one built with another model (one line)."""
    path = Path(path)
    if not path.is_file():
        raise CirclatError(f"object library {path} does not exist; build one with `circlat library build`.")
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic != b"PK":  # a zip archive, as np.savez writes
        raise CirclatError(f"object library {path} is not a library file (an .npz from `circlat library build`).")
    try:
        with np.load(path, allow_pickle=False) as d:
            version = int(d["version"]) if "version" in d else 1
            if version > VERSION:
                raise CirclatError(
                    f"object library {path} is version {version}; this ros2_circlat reads up to {VERSION}: "
                    "upgrade it or rebuild the library."
                )
            names = [str(n) for n in d["names"]]
            latents = d["latents"].astype(np.float32)
            if version == 1:  # one default-pose latent per object
                n = len(names)
                lib = Library(names, int(d["R"]), latents, np.arange(n), np.zeros(n), [""] * n, version=1)
            else:
                scan = "appearance" in d
                lib = Library(
                    names,
                    int(d["R"]),
                    latents,
                    d["object_index"].astype(np.int64),
                    d["angle"].astype(np.float64),
                    [str(c) for c in d["camera"]],
                    d["appearance"].astype(np.float32) if scan else None,
                    d["silhouette"].astype(np.float32) if scan else None,
                    model=str(d["model"]),
                    source=str(d["source"]),
                    step_deg=float(d["step_deg"]),
                )
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise CirclatError(f"object library {path} cannot be read: {e}") from None
    if R is not None and lib.R != R:
        raise CirclatError(f"object library {path} has R={lib.R} but the model has R={R}; rebuild it with this model.")
    if model and lib.model and lib.model != model:
        raise CirclatError(
            f"object library {path} was built with model {lib.model}, not this one ({model}); "
            "rebuild it with `circlat library build --checkpoint` of this model."
        )
    return lib
