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

"""The circular-latent model of Plebe & Da Lio, section 4: encoder, shift, decoder, losses.

- encoder e_phi: image (b, c, h, w) -> circular latent z (b, R)
- shift operator S_r (eq. 1): rolls z by r places, (S_r z)_i = z_(i - r mod R)
- decoder d_theta: z -> image, shared by both outputs of the forward network (eqs. 3-5)
- loss: eq. 6, plus an optional latent shift-consistency term (weight 0 = the paper's model)

A checkpoint stores this module's :class:`ModelConfig` as a plain dict next to the weights, so
``load_checkpoint(path)`` alone rebuilds the model (see ``checkpoint.py``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import torch
import torch.nn as nn
import torch.nn.functional as F

from .errors import CirclatError

PRESETS = ("fast", "paper", "polar", "centred")
GRID_RADII = ("rms", "area")  # InferenceSettings.grid_radius
MAX_VERIFY_CANDIDATES = 16  # InferenceSettings.verify_candidates


def _placements(offsets_px: tuple, scales: tuple) -> tuple:
    """Candidate grid placements (dx px, dy px, radius factor), the mask's own (0, 0, 1) first."""
    rest = [(dx, dy, k) for dx in offsets_px for dy in offsets_px for k in scales if (dx, dy, k) != (0, 0, 1.0)]
    return ((0.0, 0.0, 1.0), *((float(dx), float(dy), float(k)) for dx, dy, k in rest))


# placement_search -> the candidate placements of each view's polar grid about its mask's centroid
# and RMS radius: centre offsets in px of the model's input (64 px), radius factors
PLACEMENT_GRIDS: dict[int, tuple] = {
    1: ((0.0, 0.0, 1.0),),
    9: _placements((-2, 0, 2), (1.0,)),
    27: _placements((-2, 0, 2), (0.9, 1.0, 1.1)),
    75: _placements((-3, -1.5, 0, 1.5, 3), (0.85, 1.0, 1.15)),
}


# settings of experiments not kept, which checkpoints of earlier versions carry: accepted when off
RETIRED_SETTINGS = {"mask_refine": 0, "zoom": 0.0, "verify_intersect": False}


def _check_kinds(cfg, what: str) -> None:
    """A value of the wrong kind, named, before any arithmetic trips on it."""
    for f in fields(cfg):
        v, kind = getattr(cfg, f.name), type(f.default)
        ok = {
            bool: isinstance(v, bool),
            int: isinstance(v, int) and not isinstance(v, bool),
            float: isinstance(v, (int, float)) and not isinstance(v, bool),
            str: isinstance(v, str),
            tuple: isinstance(v, (tuple, list)),
        }.get(kind, True)
        if not ok:
            raise CirclatError(f"{what} {f.name}={v!r}; use {KINDS[kind]}.")


@dataclass(slots=True)
class InferenceSettings:
    """How a trained model is run: test-time settings that change no weight (``circlat export --set``
    and the node's parameters set them; the checkpoint stores them beside the architecture)."""

    mask_rotations: int = 1  # centred preset: average the mask over 1, 2 or 4 exact quarter turns of the
    # input (test-time augmentation; see CentredPolarEncoder.mask_probability)
    placement_search: int = 1  # centred preset: candidate polar-grid placements per view (PLACEMENT_GRIDS:
    # 1 = the mask's own; 9, 27, 75 = also nearby centres and radii); the pair's estimate takes the two
    # placements whose eq. 7 peak is highest (inverse.inverse_estimate)
    grid_radius: str = "rms"  # centred preset: the polar grid's radius from the mask: "rms" its RMS radius
    # (mask_moments; as trained), "area" the RMS radius of a disc of the mask's area (mask_area_radius: a
    # stray blob far from the object moves it less)
    verify_candidates: int = 0  # centred preset: 0 = eq. 7 on the one-pass latents; k > 0 = eq. 7's k highest
    # peaks checked by registering the two views, the current view's grid re-placed by the best
    # (registration.verified_latents; a pair-level step, so not with placement_search)
    verify_fourier_mellin: bool = False  # with verify_candidates > 0: two more candidates, the Fourier-Mellin
    # angle of the two views' masked features and its 180-degree turn (angles eq. 7's curve may lack)
    verify_window: bool = False  # with verify_candidates > 0: the estimate is eq. 7's peak within 12 degrees of
    # the chosen candidate instead of anywhere on the curve (a refinement; benches report eq. 7 as written too)
    verify_agreement: bool = False  # with verify_candidates > 0: the published confidence times the two views'
    # mask agreement at the winner's placement (registration.mask_agreement): a wrong mask or angle lowers it
    observable_min: float = 0.0  # a view whose latent's self-similarity at shifts within 10 degrees
    # (inverse.observability) is below this shows no turn (a body of revolution): its pairs get
    # confidence 0; 0 = no check. Calibrated per model (docs/experiments.md)

    def __post_init__(self):
        _check_kinds(self, "inference setting")
        if self.mask_rotations not in (1, 2, 4):
            raise CirclatError(f"mask_rotations={self.mask_rotations}; use 1, 2 or 4.")
        if self.placement_search not in PLACEMENT_GRIDS:
            raise CirclatError(
                f"placement_search={self.placement_search}; use one of {', '.join(map(str, PLACEMENT_GRIDS))}."
            )
        if not 0 <= self.verify_candidates <= MAX_VERIFY_CANDIDATES:
            raise CirclatError(f"verify_candidates={self.verify_candidates}; use 0 (off) to {MAX_VERIFY_CANDIDATES}.")
        if self.verify_candidates and self.placement_search != 1:
            raise CirclatError(
                f"verify_candidates={self.verify_candidates} needs placement_search 1 (it is "
                f"{self.placement_search}): use verify_candidates 0."
            )
        if self.grid_radius not in GRID_RADII:
            raise CirclatError(f"grid_radius={self.grid_radius!r}; use one of {', '.join(GRID_RADII)}.")
        if not 0.0 <= self.observable_min < 1.0:  # also refuses nan
            raise CirclatError(f"observable_min={self.observable_min}; use a number in [0, 1) (0 = no check).")

    def check(self, preset: str) -> None:
        """The settings that need an object-centred model (a mask head, a polar grid to place)."""
        for name, off in (("mask_rotations", 1), ("placement_search", 1), ("verify_candidates", 0)):
            if getattr(self, name) != off and preset != "centred":
                raise CirclatError(
                    f"{name}={getattr(self, name)} needs an object-centred model (preset centred); "
                    f"this one is {preset!r}: use {off}."
                )

    def summary(self) -> str:
        """``name value`` of every setting, for a start-up line."""
        return ", ".join(f"{k} {v}" for k, v in asdict(self).items())


INFERENCE_FIELDS = tuple(f.name for f in fields(InferenceSettings))


@dataclass(slots=True)
class ModelConfig:
    """The architecture of a forward network, and how it is run (``inference``). A checkpoint stores
    both as one dict, ``inference`` nested (:meth:`to_dict`); :meth:`from_dict` also reads the flat
    dicts of checkpoints written before the two were apart."""

    R: int = 120  # latent size = angular bins; the dataset's pose count (72 COIL, 120 APC)
    image_size: int = 64  # square model input in pixels; inputs are cropped/resized to it
    channels: int = 3  # 3 = RGB, 1 = grey; other inputs are converted
    preset: str = "fast"  # "fast": BatchNorm conv encoder; "paper": section 6.1; "polar": rotation-equivariant;
    # "centred": object-centred polar encoder (predicted mask -> centroid, radius -> polar grid)
    polar_sign: int = 1  # polar preset: +1 if the pose index turns counter-clockwise in the image, else -1
    width: int = 32  # fast preset: channels of the first conv layer (doubled per stage)
    hidden: int = 256  # fast preset: dense layer width on both sides of the latent
    paper_dense: tuple = (448, 128)  # paper preset: the two dense layers before the latent
    # paper preset only: False = the paper's Keras model (none); True = "paper architecture + BatchNorm"
    batchnorm: bool = False
    input_fit: str = "center_crop"  # "center_crop" to a square then resize, or "resize"
    norm_mean: tuple = (0.5, 0.5, 0.5)  # input normalisation after scaling to [0, 1]
    norm_std: tuple = (0.25, 0.25, 0.25)
    mask_width: int = 16  # centred preset: channels of the fully convolutional mask head
    polar_extent: float = 2.0  # centred preset: polar grid radius in units of the mask's RMS radius
    inference: InferenceSettings = field(default_factory=InferenceSettings)  # how it is run

    def __post_init__(self):
        _check_kinds(self, "model config")
        if not isinstance(self.inference, InferenceSettings):
            raise CirclatError(f"model config inference={self.inference!r}; use InferenceSettings.")
        self.paper_dense = tuple(self.paper_dense)
        self.norm_mean = tuple(float(v) for v in self.norm_mean)
        self.norm_std = tuple(float(v) for v in self.norm_std)
        if self.preset not in PRESETS:
            raise CirclatError(f"model preset {self.preset!r} is unknown; use one of {PRESETS}.")
        if self.R < 4:
            raise CirclatError(f"R={self.R} is too small; the circular latent needs R >= 4.")
        if self.polar_sign not in (1, -1):
            raise CirclatError(f"polar_sign={self.polar_sign}; use 1 or -1.")
        if self.channels not in (1, 3):
            raise CirclatError(f"channels={self.channels}; use 1 (grey) or 3 (RGB).")
        self.inference.check(self.preset)
        if self.input_fit not in ("center_crop", "resize"):
            raise CirclatError(f"input_fit={self.input_fit!r}; use 'center_crop' or 'resize'.")
        div = 16 if self.preset == "paper" else 8
        if self.image_size % div or self.image_size < 2 * div:
            raise CirclatError(
                f"image_size={self.image_size} does not suit the {self.preset!r} preset; "
                f"use a multiple of {div} of at least {2 * div} (e.g. 64 or 128)."
            )
        if len(self.norm_mean) != self.channels or len(self.norm_std) != self.channels:
            self.norm_mean = (self.norm_mean[0],) * self.channels
            self.norm_std = (self.norm_std[0],) * self.channels

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    def with_inference(self, **settings) -> ModelConfig:
        """This architecture run with other inference settings (checked as :meth:`from_dict` checks them)."""
        return ModelConfig.from_dict({**self.to_dict(), **settings})

    @classmethod
    def from_dict(cls, d: object) -> ModelConfig:
        """A stored config: ``inference`` nested, or (as earlier checkpoints wrote it) its settings flat
        among the architecture's; a flat setting overrides the nested one."""
        if not isinstance(d, dict):
            raise CirclatError(f"model config is a {type(d).__name__}, not a mapping of settings.")
        d = dict(d)
        for name, off in RETIRED_SETTINGS.items():  # settings of experiments not kept (docs/experiments.md)
            if name in d and d.pop(name) not in (off, None):
                raise CirclatError(
                    f"this checkpoint turns on {name}, a setting of an experiment that was not kept and is no "
                    f"longer in ros2_circlat (docs/experiments.md); re-export it with {name} at {off!r}."
                )
        inference = d.pop("inference", None) or {}
        if not isinstance(inference, dict):
            raise CirclatError(f"model config inference is a {type(inference).__name__}, not a mapping of settings.")
        inference = {**inference, **{k: d.pop(k) for k in INFERENCE_FIELDS if k in d}}
        known = {f.name for f in fields(cls)} - {"inference"}
        unknown = (set(d) - known) | (set(inference) - set(INFERENCE_FIELDS))
        if unknown:
            raise CirclatError(
                f"model config has unknown keys {sorted(unknown)}; known: {sorted(known | set(INFERENCE_FIELDS))}."
            )
        return cls(**d, inference=InferenceSettings(**inference))


KINDS = {bool: "true or false", int: "a whole number", float: "a number", str: "a string", tuple: "a list"}


# --------------------------------------------------------------------------- shift, eq. 1
def shift_matrix(R: int, n: int = 1) -> torch.Tensor:
    """Eq. 1 literally: the R x R down-shift permutation matrix raised to the power n."""
    S = torch.zeros(R, R)
    S[torch.arange(1, R), torch.arange(0, R - 1)] = 1.0
    S[0, R - 1] = 1.0
    return torch.linalg.matrix_power(S, n % R) if n % R else torch.eye(R)


def shift(z: torch.Tensor, r) -> torch.Tensor:
    """S_r z (eq. 1) as a gather, not a matrix product: (S_r z)_i = z_(i - r mod R).

    z: (b, R); r: int or (b,) integer tensor of shifts.
    """
    b, R = z.shape
    r = torch.as_tensor(r, device=z.device).long().reshape(-1)
    if r.numel() == 1:
        r = r.expand(b)
    idx = (torch.arange(R, device=z.device)[None, :] - r[:, None]) % R
    return z.gather(1, idx)


def circular_similarity(z_ref: torch.Tensor, z_cur: torch.Tensor, centre: bool = True) -> torch.Tensor:
    """Cosine similarity of z_cur with every shift S_r z_ref, all R at once (the core of eq. 7).

    Returns (b, R) with entry r = cos(z_cur, S_r z_ref). The circular cross-correlation
    sum_i z_cur[i] z_ref[i - r] comes from one FFT pair; norms are shift-invariant. Latents are
    mean-centred first: a constant component is shift-invariant and carries no angle.
    """
    if centre:
        z_ref = z_ref - z_ref.mean(dim=1, keepdim=True)
        z_cur = z_cur - z_cur.mean(dim=1, keepdim=True)
    R = z_ref.shape[1]
    corr = torch.fft.irfft(torch.fft.rfft(z_cur, dim=1) * torch.conj(torch.fft.rfft(z_ref, dim=1)), n=R, dim=1)
    norm = z_ref.norm(dim=1, keepdim=True) * z_cur.norm(dim=1, keepdim=True)
    return corr / norm.clamp_min(1e-8)


def placement_similarity(z_ref: torch.Tensor, z_cur: torch.Tensor, centre: bool = True) -> torch.Tensor:
    """:func:`circular_similarity` of every pair of placements: (b, Ka, R) and (b, Kb, R) latents ->
    (b, Ka * Kb, R), entry a * Kb + b the similarities of z_cur's placement b with z_ref's a."""
    (b, ka, R), kb = z_ref.shape, z_cur.shape[1]
    return circular_similarity(
        z_ref[:, :, None].expand(b, ka, kb, R).reshape(-1, R),
        z_cur[:, None].expand(b, ka, kb, R).reshape(-1, R),
        centre=centre,
    ).view(b, ka * kb, R)


# --------------------------------------------------------------------------- networks
def _conv_bn(cin, cout, stride):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def _deconv_bn(cin, cout):
    return nn.Sequential(
        nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class FastEncoder(nn.Module):
    """BatchNorm conv encoder: stride-2 stages down to 4x4, then two dense layers to R.
    (b, c, h, w) normalised images -> (b, R) latents."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        n = int(round(math.log2(cfg.image_size // 4)))
        chans = [cfg.channels] + [min(cfg.width * 2**i, 256) for i in range(n)]
        self.conv = nn.Sequential(*[_conv_bn(chans[i], chans[i + 1], 2) for i in range(n)])
        self.flat = chans[-1] * 16
        self.dense = nn.Sequential(
            nn.Linear(self.flat, cfg.hidden, bias=False),
            nn.BatchNorm1d(cfg.hidden),
            nn.ReLU(inplace=True),
            nn.Linear(cfg.hidden, cfg.R),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.dense(self.conv(x).flatten(1))


class FastDecoder(nn.Module):
    """Dense layer to 4x4, then stride-2 deconvolutions: (b, R) latents -> (b, c, h, w) images in [0, 1]."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        n = int(round(math.log2(cfg.image_size // 4)))
        chans = [min(cfg.width * 2**i, 256) for i in range(n)][::-1]
        self.c0 = chans[0]
        self.dense = nn.Sequential(
            nn.Linear(cfg.R, cfg.hidden),
            nn.ReLU(inplace=True),
            nn.Linear(cfg.hidden, self.c0 * 16),
            nn.ReLU(inplace=True),
        )
        ups = [_deconv_bn(chans[i], chans[i + 1]) for i in range(n - 1)]
        ups.append(nn.ConvTranspose2d(chans[-1], cfg.channels, 4, 2, 1))
        self.up = nn.Sequential(*ups)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.up(self.dense(z).view(-1, self.c0, 4, 4)))


class PaperEncoder(nn.Module):
    """Section 6.1: two conv layers alternated with max-pooling, then three dense layers.
    (b, c, h, w) normalised images -> (b, R) latents."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        bn = cfg.batchnorm
        self.conv = nn.Sequential(
            nn.Conv2d(cfg.channels, 32, 5, 1, 2),
            *([nn.BatchNorm2d(32)] if bn else []),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(4),
            nn.Conv2d(32, 64, 3, 1, 1),
            *([nn.BatchNorm2d(64)] if bn else []),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(4),
        )
        s = cfg.image_size // 16
        d1, d2 = cfg.paper_dense
        layers = [
            nn.Linear(64 * s * s, d1),
            *([nn.BatchNorm1d(d1)] if bn else []),
            nn.ReLU(inplace=True),
            nn.Linear(d1, d2),
            *([nn.BatchNorm1d(d2)] if bn else []),
            nn.ReLU(inplace=True),
            nn.Linear(d2, cfg.R),
        ]
        self.dense = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.dense(self.conv(x).flatten(1))


class PaperDecoder(nn.Module):
    """Section 6.1: three dense layers followed by three deconvolution layers (x4, x2, x2).
    (b, R) latents -> (b, c, h, w) images in [0, 1]."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.s = cfg.image_size // 16
        d1, d2 = cfg.paper_dense
        self.dense = nn.Sequential(
            nn.Linear(cfg.R, d2),
            nn.ReLU(inplace=True),
            nn.Linear(d2, d1),
            nn.ReLU(inplace=True),
            nn.Linear(d1, 64 * self.s * self.s),
            nn.ReLU(inplace=True),
        )
        self.up = nn.Sequential(
            nn.ConvTranspose2d(64, 32, 4, 4),
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(32, 16, 4, 2, 1),
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(16, cfg.channels, 4, 2, 1),
        )

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.up(self.dense(z).view(-1, 64, self.s, self.s)))


def _circ_conv(cin, cout, stride=(1, 1)):
    """3x3 conv, circular along the angle axis (dim 2), zero-padded along the radius (dim 3).

    The angle axis wraps by concatenating its last row before the first and its first after the
    last: the same values as ``F.pad(x, (0, 0, 1, 1), mode="circular")`` (and the same gradients),
    but the concatenation keeps a channels-last input channels-last, where the circular pad returns
    a contiguous tensor that the next convolution converts back (a cost on every image of the node's
    frozen channels-last trace; docs/experiments.md "Speed")."""

    class CircConv(nn.Module):
        def __init__(self):
            super().__init__()
            self.conv = nn.Conv2d(cin, cout, 3, stride, padding=(0, 1), bias=False)  # zeros along the radius
            self.bn = nn.BatchNorm2d(cout)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            x = torch.cat([x[:, :, -1:], x, x[:, :, :1]], 2)  # circular along the angle
            return F.relu(self.bn(self.conv(x)), inplace=True)

    return CircConv()


def _polar_stack(cin: int, w: int, hidden: int) -> tuple[nn.Sequential, nn.Sequential]:
    """The polar encoders' convolutions (b, cin, 2R, r) -> (b, 4w, R, r') and their 1x1 head on the
    radius-pooled features (b, 8w, R) -> (b, 1, R)."""
    conv = nn.Sequential(
        _circ_conv(cin, w),
        _circ_conv(w, w, (1, 2)),
        _circ_conv(w, 2 * w, (1, 2)),
        _circ_conv(2 * w, 2 * w, (2, 2)),
        _circ_conv(2 * w, 4 * w, (1, 1)),
    )
    head = nn.Sequential(
        nn.Conv1d(8 * w, hidden // 2, 1, bias=False),
        nn.BatchNorm1d(hidden // 2),
        nn.ReLU(inplace=True),
        nn.Conv1d(hidden // 2, 1, 1),
    )
    return conv, head


class PolarEncoder(nn.Module):
    """Beyond the paper: an encoder whose circular latent is a shift of itself under rotation by
    construction. The image is resampled on a polar grid about its centre (2R angles x size/2
    radii), so a rotation by 2 pi k / R is a circular shift by 2k rows; convolutions circular in
    angle, a stride 2 in angle and pooling over the radius keep that, giving S_k of the latent
    (eq. 1) exactly for in-plane rotations. Training then only has to make the latent distinctive
    (and, for off-axis views, approximately equivariant). (b, c, h, w) normalised images -> (b, R)."""

    grid: torch.Tensor  # (1, 2R, size/2, 2) the polar sampling grid (buffer)

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        A, nr = 2 * cfg.R, cfg.image_size // 2
        th = cfg.polar_sign * 2 * math.pi * torch.arange(A) / A
        rad = (torch.arange(nr) + 0.5) / nr
        gx = rad[None, :] * torch.cos(th)[:, None]
        gy = -rad[None, :] * torch.sin(th)[:, None]  # image y points down: -sin gives counter-clockwise
        self.register_buffer("grid", torch.stack([gx, gy], -1)[None], persistent=False)  # (1, A, nr, 2)
        self.conv, self.head = _polar_stack(cfg.channels, cfg.width, cfg.hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        polar = F.grid_sample(
            x, self.grid.expand(x.shape[0], -1, -1, -1), mode="bilinear", padding_mode="zeros", align_corners=False
        )
        f = self.conv(polar)  # (b, c, R, r')
        f = torch.cat([f.mean(3), f.amax(3)], 1)  # pool over the radius: (b, 2c, R)
        return self.head(f)[:, 0]


class MaskHead(nn.Module):
    """Fully convolutional object mask: (b, c, h, w) -> logits (b, 1, h/2, w/2).

    Stride 2, then dilated 3x3 convolutions (1, 2, 4, 8, 1): a receptive field of the whole 64 px
    frame with no dense layer, so the mask moves with the object (translation-equivariant away
    from the border)."""

    def __init__(self, cin: int, w: int):
        super().__init__()
        layers = [nn.Conv2d(cin, w, 3, 2, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True)]
        for d in (1, 2, 4, 8, 1):
            layers += [nn.Conv2d(w, w, 3, 1, d, dilation=d, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True)]
        layers.append(nn.Conv2d(w, 1, 1))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def mask_head(cfg: ModelConfig) -> MaskHead:
    """The mask head of ``cfg``: ``mask_width`` channels."""
    return MaskHead(cfg.channels, cfg.mask_width)


def quarter_turn(x: torch.Tensor, k: int) -> torch.Tensor:
    """``torch.rot90(x, k, (2, 3))`` written as flips and a transpose (the same pixels, exactly), which
    ONNX export supports (it has no rot90)."""
    k %= 4
    if k == 0:
        return x
    if k == 2:
        return x.flip(2).flip(3)
    return x.flip(3).transpose(2, 3) if k == 1 else x.transpose(2, 3).flip(3)


def mask_moments(p: torch.Tensor, eps: float = 1e-3) -> tuple[torch.Tensor, torch.Tensor]:
    """Soft mask p (b, 1, h, w) in [0, 1] -> centroid (b, 2) in grid_sample units (x right, y down,
    [-1, 1] at the frame's outer edges) and RMS radius (b,). Both turn and move with the object."""
    _b, _, h, w = p.shape
    ys = (2 * torch.arange(h, device=p.device, dtype=p.dtype) + 1) / h - 1
    xs = (2 * torch.arange(w, device=p.device, dtype=p.dtype) + 1) / w - 1
    m = p[:, 0]
    tot = m.sum((1, 2)) + eps
    cx = (m.sum(1) * xs).sum(1) / tot
    cy = (m.sum(2) * ys).sum(1) / tot
    var = ((m.sum(1) * (xs[None] - cx[:, None]) ** 2).sum(1) + (m.sum(2) * (ys[None] - cy[:, None]) ** 2).sum(1)) / tot
    return torch.stack([cx, cy], 1), var.clamp_min(1e-4).sqrt()


def mask_area_radius(p: torch.Tensor) -> torch.Tensor:
    """Soft mask p (b, 1, h, w) in [0, 1] -> the RMS radius (b,) of a uniform disc of the mask's area,
    sqrt(area / pi) / sqrt(2), in the units of :func:`mask_moments` (so a disc mask gives the same radius
    both ways). Scale-covariant like the RMS radius, but mass far from the centre weighs no more than mass
    near it: a stray blob of area a adds about a / (4 pi r) to it, against a (d^2 - r^2) / (2 r A) to the
    RMS radius r of a mask of area A when the blob lies at a distance d (``InferenceSettings.grid_radius``
    "area"; what it does to the estimates: docs/experiments.md, "Not the mask's shape")."""
    _b, _, h, w = p.shape
    area = p.sum((1, 2, 3)) * (4.0 / (h * w))
    return (area / (2 * math.pi)).clamp_min(1e-8).sqrt()


class CentredPolarEncoder(nn.Module):
    """Beyond the paper: the polar encoder about the object instead of about the image centre.

    A fully convolutional mask head finds the object (trained on masks and end to end); the mask's
    centroid c and RMS radius rho (:func:`mask_moments`; or, with ``grid_radius`` "area",
    :func:`mask_area_radius`) place a polar grid of 2R angles x size/2
    radii reaching ``polar_extent * rho``. The image, normalised per channel by its masked mean and
    standard deviation (gain, contrast, white balance drop out) and multiplied by the mask (the
    background drops out), is sampled on that grid together with the mask, then the circular
    convolutions of :class:`PolarEncoder` give the latent. By construction: a translation moves c
    with the object (the latent stays), a scale change scales rho (the latent stays), an in-plane
    rotation about any point turns the grid with the object (the latent shifts, eq. 1).

    (b, c, h, w) normalised images -> (b, R) latents; ``forward(x, aux=True)`` also returns the mask
    logits (b, 1, h/2, w/2), the centre (b, 2) and the radius (b,).
    """

    unit: torch.Tensor  # (1, 2R, size/2, 2) the polar grid for a unit radius (buffer)

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        A, nr = 2 * cfg.R, cfg.image_size // 2
        th = cfg.polar_sign * 2 * math.pi * torch.arange(A) / A
        rad = (torch.arange(nr) + 0.5) / nr
        unit = torch.stack([rad[None, :] * torch.cos(th)[:, None], -rad[None, :] * torch.sin(th)[:, None]], -1)
        self.register_buffer("unit", unit[None], persistent=False)  # (1, A, nr, 2)
        self.mask = mask_head(cfg)
        self.conv, self.head = _polar_stack(cfg.channels + 1, cfg.width, cfg.hidden)

    def forward(
        self,
        x: torch.Tensor,
        aux: bool = False,
        teacher: torch.Tensor | None = None,
        teacher_weight: float = 0.0,
        jitter: tuple[float, float] = (0.0, 0.0),
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """``teacher`` (b, 1, h, w) true masks, mixed in with ``teacher_weight`` (training warm-up:
        the polar stack learns on true masks while the mask head learns to find them).

        ``jitter`` (training only): (centre px, log radius) standard deviations of a random error
        added to each image's grid placement, so that the polar stack learns to tolerate the
        geometry errors of a mask head on objects it never saw (the returned centre and radius, and
        the mask head's losses, stay the unjittered ones).

        The mask head is trained by its own losses only (mask cross-entropy, centre and radius): the
        polar stack sees its output detached, so the shift loss cannot talk it into a degenerate
        mask (a faint uniform mask is the old image-centred polar grid again)."""
        if not aux and teacher is None and self.cfg.inference.mask_rotations > 1:
            return self._polar_latent(x, *self.inference_placement(x))
        logits = self.mask(x)
        p = torch.sigmoid(logits)
        centre_pred, radius_pred = mask_moments(p)
        p = p.detach()
        if teacher is not None and teacher_weight > 0:
            p = teacher_weight * F.adaptive_avg_pool2d(teacher, (p.shape[-2], p.shape[-1])) + (1 - teacher_weight) * p
            centre, radius = self.placement(p)
        else:  # the head's own mask: its moments are the ones just computed
            centre, radius = self.placement(p, (centre_pred.detach(), radius_pred.detach()))
        if jitter[0] > 0 or jitter[1] > 0:
            centre = centre + torch.randn_like(centre) * (jitter[0] * 2 / x.shape[-1])
            radius = radius * torch.exp(torch.randn_like(radius) * jitter[1])
        pf = F.interpolate(p, size=x.shape[-2:], mode="bilinear", align_corners=False)
        z = self._polar_latent(x, pf, centre, radius)
        return (z, logits, centre_pred, radius_pred) if aux else z

    def placement(
        self, p: torch.Tensor, moments: tuple[torch.Tensor, torch.Tensor] | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The polar grid's centre (b, 2) and radius (b,) from a mask probability p (b, 1, h, w): the
        centroid (:func:`mask_moments`, or ``moments`` when the caller has them for this p) and, by
        ``cfg.inference.grid_radius``, its RMS radius or :func:`mask_area_radius`."""
        centre, radius = mask_moments(p) if moments is None else moments
        if self.cfg.inference.grid_radius == "area":
            radius = mask_area_radius(p)
        return centre, radius

    def mask_probability(self, x: torch.Tensor, rotations: int) -> torch.Tensor:
        """Test-time augmentation of the mask head over the cyclic group of quarter turns: the head
        sees the input turned by k x 90 degrees (k < ``rotations``; 2 = 0 and 180 degrees, 4 = all
        four), each probability map is upsampled to the input's resolution (the stride-2 head's
        output grid is not symmetric under a quarter turn, the input's pixel grid is), turned back and
        averaged. With 4 the mask, and so the centroid, radius and latent, are exactly equivariant
        to quarter turns of the input (the 4 inputs are the same set, permuted), and errors of the
        head that are not equivariant partly average out. (b, c, h, w) -> (b, 1, h, w) in [0, 1]."""
        return self.rotated_mask_probabilities(x, rotations).mean(0)

    def rotated_mask_probabilities(self, x: torch.Tensor, rotations: int) -> torch.Tensor:
        """The maps that :meth:`mask_probability` averages, one per quarter turn k x (4 / ``rotations``),
        each turned back: (b, c, h, w) -> (rotations, b, 1, h, w) in [0, 1]."""
        step = 4 // rotations
        ks = [step * i for i in range(rotations)]
        logits = self.mask(torch.cat([quarter_turn(x, k) for k in ks], 0))
        p = torch.sigmoid(F.interpolate(logits, size=x.shape[-2:], mode="bilinear", align_corners=False))
        p = p.view(len(ks), -1, *p.shape[1:])  # (rotations, b, 1, h, w); no batch size read (traceable)
        return torch.stack([quarter_turn(p[i], -k) for i, k in enumerate(ks)])

    def latent_from_mask(self, x: torch.Tensor, pf: torch.Tensor) -> torch.Tensor:
        """The latent (b, R) of normalised images x given a mask probability pf (b, 1, h, w) at the
        input's resolution: the grid placed by the mask's moments (at half resolution, as the head's)."""
        centre, radius = self.placement(F.avg_pool2d(pf, 2))
        return self._polar_latent(x, pf, centre, radius)

    def placement_latents(self, x: torch.Tensor) -> torch.Tensor:
        """The latents of each image at every candidate placement of its polar grid
        (``PLACEMENT_GRIDS[cfg.inference.placement_search]``: the mask's centroid moved by a few px, its radius
        scaled), the mask's own placement first: (b, c, h, w) -> (b, K, R). Index 0 is ``forward(x)``.

        Why: given each view's true mask the polar stack is nearly exact, and its remaining error on
        clutter is where the mask head puts the grid (docs/experiments.md); the pair itself says which
        nearby placements agree best (:func:`~.inverse.inverse_estimate` on (b, K, R) latents)."""
        grid = PLACEMENT_GRIDS[self.cfg.inference.placement_search]
        pf, centre, radius = self.inference_placement(x)
        K = len(grid)
        d = torch.tensor([g[:2] for g in grid], dtype=x.dtype, device=x.device) * (2.0 / x.shape[-1])
        k = torch.tensor([g[2] for g in grid], dtype=x.dtype, device=x.device)
        feat = self._features(x, pf).repeat_interleave(K, 0)  # no batch size read (traceable)
        cs = (centre[:, None, :] + d[None]).reshape(-1, 2)
        rs = (radius[:, None] * k[None]).reshape(-1)
        return self._polar_stack(feat, cs, rs).reshape(-1, K, self.cfg.R)

    def inference_placement(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The mask at the input's resolution (b, 1, h, w) and the grid's centre (b, 2) and radius (b,)
        as inference places them: the ``mask_rotations`` average and its moments (as
        :meth:`latent_from_mask`), or one pass of the head and the moments of its own output."""
        if self.cfg.inference.mask_rotations > 1:
            pf = self.mask_probability(x, self.cfg.inference.mask_rotations)
            centre, radius = self.placement(F.avg_pool2d(pf, 2))
            return pf, centre, radius
        p = torch.sigmoid(self.mask(x))
        centre, radius = self.placement(p)
        return F.interpolate(p, size=x.shape[-2:], mode="bilinear", align_corners=False), centre, radius

    @staticmethod
    def _features(x, pf) -> torch.Tensor:
        """The image normalised by its masked mean and standard deviation, times the mask, and the
        mask: (b, c + 1, h, w)."""
        tot = pf.sum((2, 3), keepdim=True) + 1e-3
        mu = (pf * x).sum((2, 3), keepdim=True) / tot
        sd = ((pf * (x - mu) ** 2).sum((2, 3), keepdim=True) / tot).clamp_min(1e-4).sqrt()
        return torch.cat([(x - mu) / sd * pf, pf], 1)

    def _polar_latent(self, x, pf, centre, radius) -> torch.Tensor:
        """The polar stack: the masked, normalised image and the mask on the grid about ``centre``
        reaching ``polar_extent * radius``, then circular convolutions -> (b, R)."""
        return self._polar_stack(self._features(x, pf), centre, radius)

    def _polar_stack(self, feat, centre, radius) -> torch.Tensor:
        grid = centre[:, None, None, :] + self.unit * (self.cfg.polar_extent * radius)[:, None, None, None]
        polar = F.grid_sample(feat, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        f = self.conv(polar)  # (b, c, R, r')
        return self.head(torch.cat([f.mean(3), f.amax(3)], 1))[:, 0]


class ForwardNetwork(nn.Module):
    """f(x, r) = [d(e(x)), d(S_r e(x))] (eqs. 3-5); ``encoder`` alone is the inverse network's half."""

    mean: torch.Tensor  # (1, c, 1, 1) input normalisation (buffers)
    std: torch.Tensor

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        enc, dec = {
            "fast": (FastEncoder, FastDecoder),
            "paper": (PaperEncoder, PaperDecoder),
            "polar": (PolarEncoder, FastDecoder),
            "centred": (CentredPolarEncoder, FastDecoder),
        }[cfg.preset]
        self.encoder = enc(cfg)
        self.decoder = dec(cfg)
        self.has_decoder = True  # False: loaded from an encoder-only checkpoint (the decoder is untrained)
        self.register_buffer("mean", torch.tensor(cfg.norm_mean).view(1, -1, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(cfg.norm_std).view(1, -1, 1, 1), persistent=False)

    def normalise(self, x01: torch.Tensor) -> torch.Tensor:
        return (x01 - self.mean) / self.std

    def encode(self, x01: torch.Tensor) -> torch.Tensor:
        """e_phi: images in [0, 1], (b, c, h, w) -> circular latents (b, R)."""
        return self.encoder(self.normalise(x01))

    def encode_latents(self, x01: torch.Tensor) -> torch.Tensor:
        """What the inverse network compares: :meth:`encode`'s (b, R), or with ``placement_search`` > 1
        the (b, K, R) latents of every candidate grid placement
        (:meth:`CentredPolarEncoder.placement_latents`)."""
        if self.cfg.inference.placement_search > 1 and isinstance(self.encoder, CentredPolarEncoder):
            return self.encoder.placement_latents(self.normalise(x01))
        return self.encode(x01)

    def forward(self, x01: torch.Tensor, r) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Eqs. 3-5. Returns (x~, x~^(alpha), z) with x~ images in [0, 1]."""
        if not self.has_decoder:
            raise CirclatError(
                "this model was loaded from an encoder-only checkpoint: it has no trained decoder "
                "(the forward network); use the training checkpoint."
            )
        z = self.encode(x01)
        both = self.decoder(torch.cat([z, shift(z, r)], 0))
        x_rec, x_rot = both.split(z.shape[0], 0)
        return x_rec, x_rot, z


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


@dataclass
class LossWeights:
    lambda_1: float = 0.5  # eq. 6: weight of the reconstruction of x
    lambda_2: float = 0.5  # eq. 6: weight of the prediction of x^(alpha)
    lambda_shift: float = 0.0  # shift-consistency cross-entropy; 0 = the paper's model
    temperature: float = 0.1  # softmax temperature over the R cosine similarities
    lambda_mask: float = 1.0  # centred preset: weight of the mask head's losses (when masks are given)
    lambda_geom: float = 0.1  # centred preset: mask centre error (px) + 10 |log radius ratio|, inside lambda_mask
    # centred preset, training only: random errors (standard deviations: centre in px of the input, log
    # radius) added to the polar grid's placement (CentredPolarEncoder.forward's jitter); 0 = none
    grid_jitter_px: float = 0.0
    grid_jitter_log_radius: float = 0.0


def _mask_head_terms(logits, c_pred, r_pred, masks, size: int) -> tuple[torch.Tensor, ...]:
    """The mask head against the true masks (b, 1, h, w): (pooled target, binary cross-entropy, centre
    error in px of the ``size`` px input, abs log radius ratio); the centre and radius are what place
    the polar grid (:func:`mask_moments`), both errors scale-free."""
    tgt = F.adaptive_avg_pool2d(masks, logits.shape[-2:])
    bce = F.binary_cross_entropy_with_logits(logits, tgt)
    c_true, r_true = mask_moments(tgt)
    centre_px = ((c_pred - c_true).abs().sum(1) * size / 2).mean()
    log_radius = (torch.log(r_pred) - torch.log(r_true)).abs().mean()
    return tgt, bce, centre_px, log_radius


def mask_loss(
    model: ForwardNetwork,
    x01: torch.Tensor,
    masks: torch.Tensor,
    w: LossWeights,
) -> dict[str, torch.Tensor]:
    """The centred preset's mask head alone (training stage ``train_only: mask``): binary
    cross-entropy + soft Dice against the true masks (b, 1, h, w), plus ``lambda_geom`` times the
    centre error (px of the model input) and 10 |log radius ratio| of :func:`mask_moments`: the
    centre and radius are what place the polar grid. The polar stack and the decoder are not run."""
    enc = model.encoder
    if not isinstance(enc, CentredPolarEncoder):
        raise TypeError("mask_loss needs the centred preset (it has no mask head otherwise).")
    xn = model.normalise(x01)
    logits = enc.mask(xn)
    p = torch.sigmoid(logits)
    moments = mask_moments(p)
    tgt, bce, centre_px, radius = _mask_head_terms(logits, *moments, masks, x01.shape[-1])
    dice = 1 - ((2 * (p * tgt).sum((1, 2, 3)) + 1) / (p.sum((1, 2, 3)) + tgt.sum((1, 2, 3)) + 1)).mean()
    total = w.lambda_mask * (bce + dice + w.lambda_geom * (centre_px + 10 * radius))
    out = {
        "mask_bce": bce.detach(),
        "dice": dice.detach(),
        "centre_px": centre_px.detach(),
        "log_radius": radius.detach(),
    }
    return {"loss": total, **out}


def forward_loss(
    model: ForwardNetwork,
    x01: torch.Tensor,
    x_rot01: torch.Tensor,
    r: torch.Tensor,
    w: LossWeights,
    targets: tuple | None = None,
    masks: tuple | None = None,
    teacher_weight: float = 0.0,
) -> dict[str, torch.Tensor]:
    """Eq. 6 (+ optional shift-consistency term); returns the total and each part.

    The shift-consistency term is a cross-entropy over the R similarities cos(e(x^alpha), S_k e(x))
    with the true shift r as the class: it asks the encoder directly for what eq. 7 reads out.
    ``targets`` (x, x^alpha) replaces the decoder's targets (eq. 6 on clean views when the inputs are
    perturbed); ``masks`` (m, m^alpha), (b, 1, h, w) in [0, 1], trains the centred preset's mask head
    (and, with ``teacher_weight`` > 0, is mixed into the polar grid's mask: the warm-up).
    """
    bce: torch.Tensor | None = None
    geom: torch.Tensor | None = None
    z_rot: torch.Tensor | None = None
    if masks is not None and isinstance(model.encoder, CentredPolarEncoder):
        mm = torch.cat(masks, 0)
        zz, logits, c_pred, r_pred = model.encoder(
            model.normalise(torch.cat([x01, x_rot01], 0)),
            aux=True,
            teacher=mm,
            teacher_weight=teacher_weight,
            jitter=(w.grid_jitter_px, w.grid_jitter_log_radius),
        )
        z, z_rot = zz.split(x01.shape[0], 0)
        both = model.decoder(torch.cat([z, shift(z, r)], 0))
        x_rec, x_pred = both.split(z.shape[0], 0)
        _, bce, centre_px, log_radius = _mask_head_terms(logits, c_pred, r_pred, mm, x01.shape[-1])
        geom = centre_px + 10 * log_radius
    else:
        x_rec, x_pred, z = model(x01, r)
    t_rec, t_rot = targets if targets is not None else (x01, x_rot01)
    mse_rec = F.mse_loss(x_rec, t_rec)
    mse_rot = F.mse_loss(x_pred, t_rot)
    total = w.lambda_1 * mse_rec + w.lambda_2 * mse_rot
    out = {"mse_rec": mse_rec.detach(), "mse_rot": mse_rot.detach()}
    if bce is not None and geom is not None:
        total = total + w.lambda_mask * (bce + w.lambda_geom * geom)
        out["mask_bce"] = bce.detach()
        out["centre_px"] = geom.detach()
    if w.lambda_shift > 0:
        if z_rot is None:
            z_rot = model.encode(x_rot01)
        logits = circular_similarity(z, z_rot) / w.temperature
        ce = F.cross_entropy(logits, r)
        total = total + w.lambda_shift * ce
        out["shift_ce"] = ce.detach()
    out["loss"] = total
    return out
