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

"""Camera-like views of a masked object: every image of a pair perturbed on its own.

One renderer serves training (domain randomisation) and ``circlat bench robustness``:

    view = photometric( composite( warp(object, rotation, offset, scale), background, clutter, occluder ) )

- geometry: in-plane rotation (counter-clockwise on the display positive), a translation of the
  object by ``offset`` (fraction of the frame per axis) and a scale factor, one affine
  ``grid_sample`` per image;
- scene: a textured background (:mod:`.textures`), distractor objects at the border (clutter), an
  occluder covering a share of the object's mask;
- light and sensor: gain, contrast, gamma, white balance, Gaussian blur, noise, JPEG, uint8.

Sources are premultiplied (object pixels times mask, black elsewhere) in (b, c, h, w) float [0, 1];
all random draws come from one ``torch.Generator`` so a run is reproducible from its seed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from ..errors import CirclatError
from .textures import TEST_TEXTURES


@dataclass(frozen=True)
class Perturbation:
    """Ranges of the independent per-image perturbations (0 / 1 / off = none)."""

    offset: float = 0.0  # object translation, uniform in [-offset, offset] of the frame per axis
    scale: float = 0.0  # object scale factor, uniform in [1 - scale, 1 + scale]
    gain: float = 0.0  # brightness gain in [1 - gain, 1 + gain]
    contrast: float = 0.0  # contrast about mid-grey in [1 - contrast, 1 + contrast]
    gamma: tuple = (1.0, 1.0)  # gamma exponent range
    white_balance: float = 0.0  # per-channel gain in [1 - wb, 1 + wb]
    noise: float = 0.0  # Gaussian sensor noise sigma in grey levels (0..255)
    blur: float = 0.0  # Gaussian blur sigma in output pixels, uniform in [0, blur]
    jpeg: int = 0  # JPEG quality (0 = no JPEG); numpy path only
    background: str = "black"  # "black", "texture" (textures of the chosen split), "mixed" (training)
    clutter: int = 0  # distractor objects pasted at the border, behind the object
    occlusion: float = 0.0  # share of the object's area covered by an occluder, uniform in [occ/2, occ]
    grey: float = 0.0  # probability of converting the view to grey (training)
    texture: str = ""  # bench only: backgrounds from the one test photograph of this name ("" = any of them)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["gamma"] = list(self.gamma)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Perturbation:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise CirclatError(f"perturbation has unknown keys {unknown}; known keys: {sorted(known)}.")
        d = dict(d)
        if "gamma" in d:
            d["gamma"] = tuple(float(v) for v in d["gamma"])
        return cls(**d)


ROBOT = Perturbation(offset=0.10, scale=0.15, gain=0.4, gamma=(0.7, 1.4), noise=6.0, background="texture")
"""The combined "robot" level: offset +-10 % of the frame, scale +-15 %, gain 0.6-1.4, gamma 0.7-1.4,
noise sigma 6 grey levels, a real texture photograph as background."""

TRAIN = Perturbation(
    offset=0.15,
    scale=0.25,
    gain=0.5,
    contrast=0.3,
    gamma=(0.6, 1.6),
    white_balance=0.2,
    noise=10.0,
    blur=1.2,
    background="mixed",
    clutter=2,
    occlusion=0.2,
    grey=0.3,
)
"""Domain randomisation used for training the default model (wider than every bench level)."""


def sweep_families() -> dict[str, list[tuple[str, Perturbation]]]:
    """The bench's perturbation families, each a magnitude sweep: {family: [(level label, Perturbation)]}."""
    P = Perturbation
    return {
        "clean": [("none", P())],
        "offset": [(f"{int(m * 100)} %", P(offset=m)) for m in (0.01, 0.02, 0.05, 0.10, 0.20)],
        "scale": [(f"+-{int(m * 100)} %", P(scale=m)) for m in (0.05, 0.10, 0.15, 0.25)],
        "light": [
            (
                f"gain +-{m:.1f}, gamma {1 - 0.75 * m:.2f}-{1 + m:.2f}",
                P(gain=m, contrast=m / 2, gamma=(1 - 0.75 * m, 1 + m)),
            )
            for m in (0.1, 0.2, 0.4)
        ],
        "white balance": [(f"+-{int(m * 100)} %", P(white_balance=m)) for m in (0.1, 0.2, 0.3)],
        "noise": [(f"sigma {m:g}", P(noise=m)) for m in (2.0, 6.0, 12.0)],
        "blur": [(f"sigma {m:g} px", P(blur=m)) for m in (0.5, 1.0, 2.0)],
        "jpeg": [(f"quality {q}", P(jpeg=q)) for q in (90, 50, 20)],
        "background": [
            ("texture", P(background="texture")),
            ("texture + 1 distractor", P(background="texture", clutter=1)),
            ("texture + 3 distractors", P(background="texture", clutter=3)),
        ],
        "occlusion": [(f"{int(m * 100)} %", P(occlusion=m)) for m in (0.1, 0.2, 0.3)],
        "robot": [("robot", ROBOT)],
        # the robot level on each test photograph alone: which backgrounds the error comes from
        "robot backgrounds": [(name, replace(ROBOT, texture=name)) for name in TEST_TEXTURES],
    }


# --------------------------------------------------------------------------- geometry
def rotation_affine(rot: torch.Tensor, offset: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(b,) angles (counter-clockwise on the display), (b, 2) offsets (normalised [-1, 1] units,
    x right, y down), (b,) scales -> (b, 2, 3) ``affine_grid`` matrices output -> source.

    The object's source point p lands at d + s M(rot) p, M(t) = [[cos t, sin t], [-sin t, cos t]]
    (y points down, so this turns counter-clockwise as displayed); the inverse is sampled.
    """
    c, s = torch.cos(rot), torch.sin(rot)
    inv = torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2) / scale[:, None, None]
    t = -(inv @ offset[:, :, None])
    return torch.cat([inv, t], 2)


def warp(src: torch.Tensor, rot, offset, scale, size: int, padding: str = "zeros") -> torch.Tensor:
    """Sample src (b, c, h, w) through :func:`rotation_affine` onto a (b, c, size, size) frame."""
    theta = rotation_affine(rot, offset, scale).to(src.dtype)
    grid = F.affine_grid(theta, [src.shape[0], src.shape[1], size, size], align_corners=False)
    return F.grid_sample(src, grid, mode="bilinear", padding_mode=padding, align_corners=False)


def _uniform(gen, b, lo, hi):
    return lo + (hi - lo) * torch.rand(b, generator=gen)


def gaussian_blur(x: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """Per-image Gaussian blur, sigma (b,) in pixels (0 = unchanged)."""
    b, c, h, w = x.shape
    k = 2 * int(math.ceil(3 * float(sigma.max()))) + 1 if float(sigma.max()) > 0 else 1
    if k == 1:
        return x
    t = torch.arange(k, dtype=x.dtype) - k // 2
    sg = sigma.clamp_min(1e-3).to(x.dtype)[:, None]
    ker = torch.exp(-0.5 * (t[None] / sg) ** 2)
    ker = ker / ker.sum(1, keepdim=True)
    ker = torch.where(sigma[:, None] > 0.05, ker, (t[None] == 0).to(x.dtype))
    ker = ker.repeat_interleave(c, 0)  # (b*c, k)
    y = x.reshape(1, b * c, h, w)
    y = F.conv2d(F.pad(y, (k // 2, k // 2, 0, 0), mode="replicate"), ker[:, None, None, :], groups=b * c)
    y = F.conv2d(F.pad(y, (0, 0, k // 2, k // 2), mode="replicate"), ker[:, None, :, None], groups=b * c)
    return y.reshape(b, c, h, w)


@dataclass
class Views:
    """A batch of rendered views: images (b, c, S, S) in [0, 1], the object's mask (b, 1, S, S) and,
    when asked, the clean view (same rotation, centred, scale 1, black background)."""

    images: torch.Tensor
    masks: torch.Tensor
    clean: torch.Tensor | None = None


def render(
    src: torch.Tensor,
    mask: torch.Tensor,
    rot: torch.Tensor,
    p: Perturbation,
    size: int,
    gen: torch.Generator,
    backgrounds: torch.Tensor | None = None,
    distractors: tuple | None = None,
    clean: bool = False,
) -> Views:
    """Render one view per source with independent draws of every perturbation in ``p``.

    src (b, c, h, w) premultiplied object in [0, 1]; mask (b, 1, h, w); rot (b,) radians.
    backgrounds: (n, c, T, T) texture bank (needed unless p.background == "black").
    distractors: (images, masks) bank of other objects for clutter.
    """
    b, c = src.shape[:2]
    dev = src.device
    off = (torch.rand(b, 2, generator=gen) * 2 - 1) * p.offset * 2  # fraction of the frame -> [-1, 1] units
    sc = _uniform(gen, b, 1 - p.scale, 1 + p.scale)
    obj = warp(torch.cat([src, mask], 1), rot, off.to(dev), sc.to(dev), size)
    img, m = obj[:, :c], obj[:, c:].clamp(0, 1)
    out = torch.zeros(b, c, size, size, device=dev, dtype=src.dtype)
    if p.background != "black":
        if backgrounds is None:
            raise CirclatError(f"background {p.background!r} needs a texture bank.")
        out = sample_backgrounds(backgrounds, b, size, gen, mixed=p.background == "mixed").to(dev, src.dtype)
    if p.clutter and distractors is not None:
        di, dm = distractors
        for _ in range(p.clutter):
            j = torch.randint(len(di), (b,), generator=gen)
            ang = torch.rand(b, generator=gen) * 2 * math.pi
            r = _uniform(gen, b, 1.0, 1.5)  # centre near or beyond the frame's edge: a neighbour in the bin
            d = torch.stack([torch.cos(ang) * r, torch.sin(ang) * r], 1)
            spin = torch.rand(b, generator=gen) * 2 * math.pi
            dv = warp(
                torch.cat([as_float(di[j]), as_float(dm[j])], 1).to(dev, src.dtype),
                spin,
                d.to(dev),
                _uniform(gen, b, 0.6, 1.0).to(dev),
                size,
            )
            out = dv[:, :c] + out * (1 - dv[:, c:].clamp(0, 1))
    out = img + out * (1 - m)
    if p.occlusion > 0:
        out, m = _occlude(out, m, p.occlusion, gen)
    out = photometric(out, p, gen)
    cl = warp(src, rot, torch.zeros(b, 2, device=dev), torch.ones(b, device=dev), size) if clean else None
    return Views(out, m, cl)


def as_float(t: torch.Tensor) -> torch.Tensor:
    """uint8 banks (0..255) -> float [0, 1]; float tensors pass through."""
    return t.float() / 255.0 if t.dtype == torch.uint8 else t


def _occlude(img, m, share, gen):
    """Cover about U(share/2, share) of each object's mask area with a flat grey disc."""
    b, _c, S, _ = img.shape
    ys, xs = torch.meshgrid(torch.arange(S, dtype=img.dtype), torch.arange(S, dtype=img.dtype), indexing="ij")
    area = m.sum((1, 2, 3)).cpu()
    frac = _uniform(gen, b, share / 2, share)
    rad = torch.sqrt(frac * area / math.pi)
    # the disc's centre: a random object pixel, found through the mask's cumulative sum
    flat = (m[:, 0].reshape(b, -1) > 0.5).float().cpu()
    cs = flat.cumsum(1)
    pick = (torch.rand(b, generator=gen) * cs[:, -1].clamp_min(1)).ceil()
    idx = (cs < pick[:, None]).sum(1).clamp_max(S * S - 1)
    cy, cx = (idx // S).to(img.dtype), (idx % S).to(img.dtype)
    disc = ((ys[None] - cy[:, None, None]) ** 2 + (xs[None] - cx[:, None, None]) ** 2) <= rad[:, None, None] ** 2
    disc = disc.to(img.device, img.dtype)[:, None]
    grey = torch.rand(b, 1, 1, 1, generator=gen).to(img.device, img.dtype)
    return img * (1 - disc) + grey * disc, m * (1 - disc)


def photometric(x: torch.Tensor, p: Perturbation, gen: torch.Generator) -> torch.Tensor:
    """Light and sensor: white balance, gain, contrast, gamma, grey, blur, noise (all per image)."""
    b, c = x.shape[:2]
    dev, dt = x.device, x.dtype
    if p.white_balance > 0 and c == 3:
        x = x * _uniform(gen, b * c, 1 - p.white_balance, 1 + p.white_balance).view(b, c, 1, 1).to(dev, dt)
    if p.gain > 0:
        x = x * _uniform(gen, b, 1 - p.gain, 1 + p.gain).view(b, 1, 1, 1).to(dev, dt)
    if p.contrast > 0:
        x = (x - 0.5) * _uniform(gen, b, 1 - p.contrast, 1 + p.contrast).view(b, 1, 1, 1).to(dev, dt) + 0.5
    x = x.clamp(0, 1)
    if p.gamma[0] != 1.0 or p.gamma[1] != 1.0:
        x = x.clamp_min(1e-6) ** _uniform(gen, b, *p.gamma).view(b, 1, 1, 1).to(dev, dt)
    if p.grey > 0 and c == 3:
        g = (x * torch.tensor([0.299, 0.587, 0.114], device=dev, dtype=dt).view(1, 3, 1, 1)).sum(1, keepdim=True)
        sel = (torch.rand(b, generator=gen) < p.grey).view(b, 1, 1, 1).to(dev)
        x = torch.where(sel, g.expand_as(x), x)
    if p.blur > 0:
        x = gaussian_blur(x, _uniform(gen, b, 0.0, p.blur).to(dev))
    if p.noise > 0:
        x = x + torch.randn(x.shape, generator=gen).to(dev, dt) * (p.noise / 255.0)
    return x.clamp(0, 1)


def sample_backgrounds(
    bank: torch.Tensor, b: int, size: int, gen: torch.Generator, mixed: bool = False
) -> torch.Tensor:
    """Random crops of the texture bank (random rotation, zoom, flip); ``mixed`` adds flat colours."""
    j = torch.randint(len(bank), (b,), generator=gen)
    rot = torch.rand(b, generator=gen) * 2 * math.pi
    zoom = _uniform(gen, b, 0.25, 0.7)  # share of the texture's side seen in the frame
    off = (torch.rand(b, 2, generator=gen) * 2 - 1) * (1 - zoom[:, None])
    theta = rotation_affine(rot, torch.zeros(b, 2), torch.ones(b))
    theta[:, :, :2] *= zoom[:, None, None]
    theta[:, :, 2] = off
    grid = F.affine_grid(theta, [b, bank.shape[1], size, size], align_corners=False)
    out = F.grid_sample(bank[j], grid, mode="bilinear", padding_mode="reflection", align_corners=False)
    if mixed:
        tint = torch.rand(b, bank.shape[1], 1, 1, generator=gen)
        flat = (tint * torch.rand(b, 1, 1, 1, generator=gen)).expand_as(out)
        sel = torch.rand(b, generator=gen)
        out = torch.where((sel < 0.25).view(b, 1, 1, 1), flat, out)
        out = torch.where((sel < 0.05).view(b, 1, 1, 1), torch.zeros_like(out), out)
    return out


def scene_backgrounds(
    bank: torch.Tensor,
    images: torch.Tensor,
    masks: torch.Tensor,
    n: int,
    seed: int = 0,
    per_scene: tuple[int, int] = (4, 10),
    scale: tuple[float, float] = (0.25, 0.7),
) -> torch.Tensor:
    """Cluttered backgrounds: ``n`` textures of ``bank`` (n_bank, c, T, T), each with ``per_scene``
    (low, high) other objects laid on it anywhere, at any turn, each at a scale of ``scale`` times
    the texture's side and its own gain: a bin or a table of things rather than a texture, as a real
    photograph behind an object is (a cup's rim, a spoon, a gantry; the bench's coffee and rocket
    photographs). Frames cut from them (:func:`sample_backgrounds`) then hold object-like parts that
    are not the object, which the object, rendered on top, must be told from.

    images, masks: (m, c', h, w) premultiplied object canvases in [0, 1] or uint8 and their masks
    (the training objects, never test ones); grey and colour are matched to the bank's channels.
    -> (n, c, T, T) float in [0, 1]."""
    g = torch.Generator().manual_seed(seed)
    c, T = bank.shape[1], bank.shape[-1]
    out = as_float(bank[torch.randint(len(bank), (n,), generator=g)]).clone()
    count = torch.randint(per_scene[0], per_scene[1] + 1, (n,), generator=g)
    for i in range(per_scene[1]):
        j = torch.randint(len(images), (n,), generator=g)
        src, m = as_float(images[j]), as_float(masks[j])
        if src.shape[1] != c:  # grey objects on colour textures, or the reverse
            src = src.mean(1, keepdim=True).expand(-1, c, -1, -1)
        off = (torch.rand(n, 2, generator=g) * 2 - 1) * 0.9
        spin = torch.rand(n, generator=g) * 2 * math.pi
        dv = warp(torch.cat([src, m], 1), spin, off, _uniform(g, n, *scale), T)
        on = (count > i).to(out.dtype).view(n, 1, 1, 1)
        gain = _uniform(g, n, 0.6, 1.3).view(n, 1, 1, 1)
        a = dv[:, c:].clamp(0, 1) * on
        out = (dv[:, :c] * gain * on + out * (1 - a)).clamp(0, 1)
    return out


def to_uint8(x: torch.Tensor, jpeg: int = 0) -> np.ndarray:
    """(b, c, S, S) [0, 1] -> (b, S, S, c) uint8, optionally through JPEG at quality ``jpeg``."""
    a = (x.clamp(0, 1) * 255 + 0.5).to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()
    if jpeg:
        out = np.empty_like(a)
        for i, im in enumerate(a):
            bgr = im if im.shape[2] == 1 else im[:, :, ::-1]
            _ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg)])
            dec = np.asarray(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED))  # our own encoding: never None
            out[i] = dec.reshape(im.shape) if im.shape[2] == 1 else dec[:, :, ::-1]
        a = out
    return a


class RandomisedPairs:
    """Training pairs with every image perturbed on its own (domain randomisation).

    sources: (objects, poses, c, H, W) premultiplied object canvases and masks (objects, poses, 1, H, W)
    of the training objects; poses may be 1 (in-plane only, COIL-proc style) or the pose set's
    turntable poses, whose index turns ``pose_sign`` (+1 counter-clockwise on the display).

    A pair: object o, pose p, pose shift q, an in-plane shift k and a continuous base angle t:
    x = view(o, p, t), x^alpha = view(o, p + q, t + 2 pi k / R), true latent shift r = q R / P + k.
    Views are rendered at twice the model size and area-averaged (as the node's resize does).
    """

    def __init__(
        self,
        images: torch.Tensor,
        masks: torch.Tensor,
        R: int,
        size: int,
        p: Perturbation,
        backgrounds: torch.Tensor | None,
        seed: int = 0,
        pose_sign: int = 1,
        inplane: bool = True,
        every_rot: int = 1,
    ):
        self.images, self.masks, self.R, self.size, self.p = images, masks, R, size, p
        self.P = images.shape[1]
        if R % self.P and self.P > 1:
            raise CirclatError(f"R={R} is not a multiple of the {self.P} poses.")
        self.backgrounds, self.pose_sign, self.inplane, self.every_rot = backgrounds, pose_sign, inplane, every_rot
        self.gen = torch.Generator().manual_seed(seed)
        flat_i = images.reshape(-1, *images.shape[2:])
        flat_m = masks.reshape(-1, *masks.shape[2:])
        self.distractors = (flat_i, flat_m)

    def sample(self, b: int) -> tuple:
        """-> (x, x^alpha) (b, c, size, size) in [0, 1], r (b,) int64, masks (m, m^alpha), clean (x, x^alpha)."""
        g = self.gen
        n_objects = self.images.shape[0]
        o = torch.randint(n_objects, (b,), generator=g)
        p = torch.randint(self.P, (b,), generator=g)
        q = torch.randint(self.P, (b,), generator=g) if self.P > 1 else torch.zeros(b, dtype=torch.long)
        q = (q // self.every_rot) * self.every_rot
        k = torch.randint(self.R, (b,), generator=g) if self.inplane else torch.zeros(b, dtype=torch.long)
        t = torch.rand(b, generator=g) * 2 * math.pi if self.inplane else torch.zeros(b)
        p2 = (p + q) % self.P
        r = (self.pose_sign * q * (self.R // self.P) + k) % self.R
        rot2 = t + 2 * math.pi * k / self.R
        S = 2 * self.size
        va = render(
            as_float(self.images[o, p]),
            as_float(self.masks[o, p]),
            t,
            self.p,
            S,
            g,
            self.backgrounds,
            self.distractors,
            clean=True,
        )
        vb = render(
            as_float(self.images[o, p2]),
            as_float(self.masks[o, p2]),
            rot2,
            self.p,
            S,
            g,
            self.backgrounds,
            self.distractors,
            clean=True,
        )
        pool = lambda v: F.avg_pool2d(v, 2)  # noqa: E731
        return (pool(va.images), pool(vb.images), r, (pool(va.masks), pool(vb.masks)), (pool(va.clean), pool(vb.clean)))
