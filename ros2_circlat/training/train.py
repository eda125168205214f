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

"""Train the forward network (eq. 6, optionally with shift consistency): ``circlat train``.

A YAML config names the data (a processed pose set, or ``procedural``), the object fold, the
model (:class:`ModelConfig`), the loss weights (:class:`LossWeights`) and the optimiser. Runs
show a progress bar, validate on the held-out objects, write checkpoints atomically and can
``--resume``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
import yaml
from tqdm import tqdm

from ..checkpoint import read_checkpoint, save_checkpoint
from ..data.poseset import PairSampler, PoseSet, load_poseset
from ..data.procedural import make_procedural
from ..errors import CirclatError
from ..model import (
    ForwardNetwork,
    InferenceSettings,
    LossWeights,
    ModelConfig,
    forward_loss,
    mask_loss,
    parameter_count,
)
from ..preprocess import to_tensor


@dataclass
class TrainConfig:
    data: str = "procedural"  # a pose-set folder, or "procedural" for the built-in shapes
    procedural: dict = field(default_factory=lambda: {"n_objects": 12, "poses": 36, "size": 32, "seed": 0})
    fold: int = 0  # which of the pose set's object folds is held out for testing
    label: str = ""  # row label in evaluation tables (e.g. "Iter 1", "N5"); default from fold/camera
    model: dict = field(default_factory=dict)  # ModelConfig fields; R defaults to the pose count
    loss: dict = field(default_factory=dict)  # LossWeights fields
    every_rot: int = 1  # the paper's shift subsampling: r in range(0, R, every_rot)
    batch_size: int = 64
    lr: float = 1e-3
    lr_schedule: str = "cosine"  # "cosine" decays to 5% of lr over `steps`; "constant"
    weight_decay: float = 0.0
    steps: int = 2000
    max_minutes: float | None = None  # stop early (and checkpoint) after this wall time
    stop_after: int | None = None  # stop (and checkpoint) at this step of a `steps`-long schedule
    augment: dict = field(default_factory=lambda: SECTIONS["augment"]())
    # Independent per-image perturbations (data/perturb.py Perturbation fields, or "train" for its
    # TRAIN preset); empty = the paper's pairs of clean pose-set images.
    perturb: dict | str = field(default_factory=dict)
    # Randomised pairs: canvas pad factor, extra in-plane rotations, pose direction (+1/-1/"auto")
    sources: dict = field(default_factory=lambda: SECTIONS["sources"]())
    val_objects: int = 0  # training objects held out for validation; 0: no validation split, and the
    # periodic evaluation (labelled "test objects" in the log and in meta["validated_on"]) is on the test objects
    # centred preset warm-up: true masks place the polar grid for the first `teacher[0]` share of the
    # steps, then fade out linearly until `teacher[1]` (the mask head learns meanwhile)
    teacher: tuple = (0.0, 0.0)
    # randomised pairs: extra in-plane sources from real COIL images, e.g. {src: DIR, objects: "1-10",
    # share: 0.5} (share of each batch); the other COIL objects stay unseen for the benchmark
    coil: dict = field(default_factory=dict)
    # the mask head (train_only: mask) also on rendered table-top scenes (data.scenes.SceneViews):
    # {src: DIR of `circlat data scenes`, share: 0.5} (share of each batch), the target's mask its truth
    rendered_scenes: dict = field(default_factory=dict)
    # the training texture bank: how many procedural and structured textures join the photographs,
    # and how many cluttered scenes of training objects laid on bank textures (data.perturb.scene_backgrounds)
    # (extra_photos: two more photographs, data.textures.EXTRA_TRAIN_TEXTURES; recoloured: that many
    # hue-turned copies of every training photograph, data.textures.recoloured)
    textures: dict = field(default_factory=lambda: SECTIONS["textures"]())
    init_from: str = ""  # start from this checkpoint's weights (a second training stage); "" = random
    # "mask": train the centred preset's mask head alone (model.mask_loss), every other weight frozen
    # from init_from (whose model config may differ in mask_width: the head then starts afresh);
    # "polar": the reverse, everything but the mask head (frozen from init_from, BatchNorm statistics
    # included): the polar stack learns on the masks the head it will serve with actually predicts
    train_only: str = ""
    device: str = "cpu"  # "cuda" under torchrun: one GPU per local rank
    precision: str = "fp32"  # "bf16": mixed precision (autocast) on CUDA; CPUs train in fp32
    threads: int | None = None
    seed: int = 0
    out: str = "runs/model.pt"
    ckpt_every: int = 500
    eval_every: int = 250

    @classmethod
    def from_yaml(cls, path) -> TrainConfig:
        path = Path(path)
        if not path.is_file():
            raise CirclatError(f"config file {path} does not exist.")
        try:
            d = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as e:
            raise CirclatError(f"config file {path} is not valid YAML: {e}") from None
        if not isinstance(d, dict):
            raise CirclatError(f"config file {path} must hold a mapping of settings.")
        cfg = cls()
        for k, v in d.items():
            cfg.set(k, v, where=f"config file {path}")
        base = path.parent
        relative = cfg.data != "procedural" and not Path(cfg.data).is_absolute() and not Path(cfg.data).exists()
        if relative and (base / cfg.data).exists():
            cfg.data = str(base / cfg.data)
        return cfg

    def apply_overrides(self, overrides: list[str]) -> None:
        """``KEY=VALUE`` strings (``circlat train --set``), each value read as YAML, each key checked
        by :meth:`set`."""
        for kv in overrides:
            k, eq, v = kv.partition("=")
            if not eq or not k:
                raise CirclatError(f"--set {kv!r}: write KEY=VALUE, e.g. steps=500 or model.R=72.")
            try:
                val = yaml.safe_load(v)
            except yaml.YAMLError:
                val = v
            self.set(k.strip(), val, where=f"--set {kv}")

    def set(self, key: str, value, where: str = "--set") -> None:
        """Set one setting, ``steps`` or ``section.key`` (``model.R``, ``loss.lambda_shift``), checking
        the key against the known ones and the value against the default's type: every mistake is a
        CirclatError naming the key and what is allowed."""
        top, _, sub = key.partition(".")
        known = {f.name: f for f in fields(self)}
        if top not in known:
            raise CirclatError(f"{where}: unknown setting {top!r}; known: {', '.join(sorted(known))}.")
        if not sub:
            if top == "perturb" and isinstance(value, str):
                if value != "train":
                    raise CirclatError(
                        f"{where}: perturb is a mapping of Perturbation fields or the preset 'train'; got {value!r}."
                    )
                self.perturb = value
                return
            if top in SECTIONS and isinstance(value, dict):
                section = {} if top in ("model", "loss", "coil", "perturb") else dict(getattr(self, top))
                setattr(self, top, section)
                for k, v in value.items():
                    self.set(f"{top}.{k}", v, where)
                return
            setattr(self, top, _checked(f"{where}: {top}", value, _default(self, top)))
            return
        if top not in SECTIONS:
            raise CirclatError(
                f"{where}: {top!r} has no keys (it is a {type(getattr(self, top)).__name__}); write {top}=VALUE."
            )
        defaults = SECTIONS[top]()
        if sub not in defaults:
            raise CirclatError(f"{where}: unknown key {sub!r} in {top}; known: {', '.join(sorted(defaults))}.")
        section = getattr(self, top)
        if not isinstance(section, dict):  # perturb: "train" preset
            section = {}
            setattr(self, top, section)
        section[sub] = _checked(f"{where}: {top}.{sub}", value, defaults[sub])


def _default(cfg: TrainConfig, name: str):
    f = next(f for f in fields(cfg) if f.name == name)
    return f.default_factory() if f.default_factory is not MISSING else f.default


def _checked(what: str, value, default):
    """``value`` if it has the default's type (an int where a float is wanted is fine), else an error."""
    if default is None or value is None:
        return value
    kinds = {
        bool: (bool,),
        int: (int,),
        float: (int, float),
        str: (str,),
        tuple: (list, tuple),
        list: (list, tuple),
        dict: (dict,),
    }
    want = kinds.get(type(default), (type(default),))
    if (isinstance(value, bool) and bool not in want) or not isinstance(value, want):
        raise CirclatError(
            f"{what} takes {'an' if type(default) is int else 'a'} {type(default).__name__} "
            f"(like {default!r}); got {value!r}."
        )
    return tuple(value) if isinstance(default, tuple) and isinstance(value, (list, tuple)) else value


def _dataclass_defaults(cls) -> dict:
    inst = cls()
    return {f.name: getattr(inst, f.name) for f in fields(cls)}


def _procedural_defaults() -> dict:
    import inspect

    return {k: p.default for k, p in inspect.signature(make_procedural).parameters.items()}


def _perturb_defaults() -> dict:
    """Perturbation's fields but ``texture``: that one names a test photograph of the bench, which
    training never sees (its backgrounds come from the ``textures`` section's bank)."""
    from ..data.perturb import Perturbation

    return {k: v for k, v in _dataclass_defaults(Perturbation).items() if k != "texture"}


# the nested sections of TrainConfig and their known keys with typed defaults (augment, sources and
# textures are also TrainConfig's defaults)
SECTIONS: dict[str, Callable[[], dict]] = {
    "model": lambda: {  # the architecture and its inference settings, flat (ModelConfig.from_dict reads both)
        **{k: v for k, v in _dataclass_defaults(ModelConfig).items() if k != "inference"},
        **_dataclass_defaults(InferenceSettings),
    },
    "loss": lambda: _dataclass_defaults(LossWeights),
    "procedural": _procedural_defaults,
    "augment": lambda: {"translate": 0.0, "jitter": 0.0},
    "sources": lambda: {"pad": 1.6, "inplane": True, "pose_sign": "auto"},
    "coil": lambda: {"src": "", "objects": "", "share": 0.5},
    "rendered_scenes": lambda: {"src": "", "share": 0.5},
    "textures": lambda: {"procedural": 32, "structured": 0, "scenes": 0, "extra_photos": False, "recoloured": 0},
    "perturb": _perturb_defaults,
}


def load_data(cfg: TrainConfig) -> PoseSet:
    if cfg.data == "procedural":
        return make_procedural(**cfg.procedural)
    return load_poseset(cfg.data)


def build_model_config(cfg: TrainConfig, ps: PoseSet) -> ModelConfig:
    m = dict(cfg.model)
    m.setdefault("R", ps.n_poses)
    m.setdefault("image_size", ps.size)
    m.setdefault("channels", ps.channels)
    mc = ModelConfig.from_dict(m)
    if ps.n_poses != mc.R:
        raise CirclatError(
            f"model R={mc.R} but the pose set {ps.name!r} has {ps.n_poses} poses; training pairs "
            f"need one latent shift per pose step, so set model.R to {ps.n_poses}."
        )
    return mc


def load_initial(model: ForwardNetwork, path: str, mask_only: bool = False, log=print) -> None:
    """Start from a checkpoint's weights (a later training stage). Its architecture must equal this
    one's (inference settings may differ: they change no weight); with ``mask_only`` (a mask-head
    stage) it may differ in ``mask_width``, and then the mask head keeps its fresh initialisation."""
    init = read_checkpoint(path)
    if init.get("encoder_only"):
        raise CirclatError(
            f"init_from {path}: an encoder-only export has no decoder; start from the training checkpoint."
        )
    theirs, ours = ModelConfig.from_dict(init["model_config"]).to_dict(), model.cfg.to_dict()
    del theirs["inference"], ours["inference"]
    fresh_head = mask_only and theirs["mask_width"] != ours["mask_width"]
    if fresh_head:
        theirs["mask_width"] = ours["mask_width"]
    if theirs != ours:
        differ = sorted(k for k in ours if theirs.get(k) != ours[k])
        raise CirclatError(f"init_from {path}: its model config differs from this one's in {', '.join(differ)}.")
    state = {
        k: v.float() if v.is_floating_point() else v
        for k, v in init["state_dict"].items()
        if not (fresh_head and k.startswith("encoder.mask."))
    }
    missing, _ = model.load_state_dict(state, strict=not fresh_head)
    if fresh_head and any(not k.startswith("encoder.mask.") for k in missing):
        raise CirclatError(f"init_from {path}: weights missing outside the mask head: {missing[:3]}.")
    log(
        f"initialised from {path} (step {init['step']})"
        + (f"; a mask head of width {model.cfg.mask_width} with fresh weights" if fresh_head else "")
    )


def augment_pair(
    x: torch.Tensor, y: torch.Tensor, aug: dict, gen: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Shared colour jitter and translation of both images of a pair (b, c, h, w) in [0, 1]."""
    b = x.shape[0]
    j = float(aug.get("jitter", 0.0))
    if j > 0:
        gain = 1 + (torch.rand(b, x.shape[1], 1, 1, generator=gen) * 2 - 1) * j
        x, y = (x * gain).clamp_(0, 1), (y * gain).clamp_(0, 1)
    t = float(aug.get("translate", 0.0))
    if t > 0:
        m = max(1, int(round(t * x.shape[-1])))
        dx, dy = torch.randint(-m, m + 1, (2,), generator=gen).tolist()
        x, y = torch.roll(x, (dy, dx), (2, 3)), torch.roll(y, (dy, dx), (2, 3))
    return x, y


def detect_polar_sign(mc: ModelConfig, ps: PoseSet, train_idx: np.ndarray, seed: int = 0) -> int:
    """Which way the pose index turns in the image: the untrained polar encoder is already
    shift-equivariant, so the sign whose inverse estimates fit the training poses better wins."""
    from dataclasses import replace

    from .evaluate import quick_inverse_eval

    objs = train_idx[:8]
    scores = {}
    for sign in (1, -1):
        torch.manual_seed(seed)
        m = ForwardNetwork(replace(mc, polar_sign=sign)).eval()
        scores[sign] = quick_inverse_eval(m, ps, objs, every_rot=max(1, ps.n_poses // 12))["E_2pi"]
    return 1 if scores[1] <= scores[-1] else -1


def detect_pose_sign(ps: PoseSet, objects: np.ndarray) -> int:
    """Which way the pose index turns on the display (+1 counter-clockwise), from the classical
    polar correlation (no training) on clean pairs a tenth of a turn apart."""
    from ..classical import polar_phase_correlation

    q = max(1, ps.n_poses // 10)
    votes = [
        np.sign(polar_phase_correlation(ps.images[o, p], ps.images[o, (p + q) % ps.n_poses], resolve_flip=False))
        for o in objects[:6]
        for p in range(0, ps.n_poses, max(1, ps.n_poses // 4))
    ]
    return 1 if np.sum(votes) >= 0 else -1


def build_randomised(
    cfg: TrainConfig,
    ps: PoseSet,
    mc: ModelConfig,
    train_idx,
    val_idx,
    seed: int,
    log=print,
    stream: int = 0,
    progress: bool = True,
) -> tuple:
    """RandomisedPairs over the training objects (drawn from ``seed + stream``: one stream per rank),
    and a fixed validation batch (robot level, training textures) over the validation objects."""
    from ..data.perturb import ROBOT, TRAIN, Perturbation, RandomisedPairs
    from ..data.textures import make_sources, texture_bank

    pert = TRAIN if isinstance(cfg.perturb, str) else Perturbation.from_dict(cfg.perturb)
    src = {"pad": 1.6, "inplane": True, "pose_sign": "auto", **cfg.sources}
    unknown = sorted(set(src) - {"pad", "inplane", "pose_sign"})
    if unknown:
        raise CirclatError(f"sources has unknown keys {unknown}; known keys: ['inplane', 'pad', 'pose_sign'].")
    sign = src["pose_sign"]
    if sign == "auto":
        sign = detect_pose_sign(ps, train_idx) if ps.n_poses > 1 else 1
        log(f"randomised pairs: pose index turns {'counter-' if sign > 0 else ''}clockwise on the display")

    def sources(objs):  # uint8 canvases: 60 objects x 120 poses stay under 1 GB
        imgs = ps.images[objs].reshape(-1, *ps.images.shape[2:])
        si, sm = make_sources(imgs, pad=float(src["pad"]))
        si, sm = (si * 255).round().to(torch.uint8), (sm * 255).round().to(torch.uint8)
        return si.view(len(objs), ps.n_poses, *si.shape[1:]), sm.view(len(objs), ps.n_poses, *sm.shape[1:])

    ti, tm = sources(train_idx)
    known = SECTIONS["textures"]()
    tex = {**known, **cfg.textures}
    unknown = sorted(set(tex) - set(known))
    if unknown:
        raise CirclatError(f"textures has unknown keys {unknown}; known keys: {sorted(known)}.")
    bank = texture_bank(
        "train",
        size=256,
        seed=seed,
        n_procedural=int(tex["procedural"]),
        n_structured=int(tex["structured"]),
        extra_photos=bool(tex["extra_photos"]),
        n_recoloured=int(tex["recoloured"]),
    )
    coil = None
    if cfg.coil:
        from ..data.textures import coil_sources, parse_objects

        unknown = sorted(set(cfg.coil) - {"src", "objects", "share"})
        if unknown or "src" not in cfg.coil:
            raise CirclatError(
                f"coil needs src (a COIL image folder), optional objects and share; got {sorted(cfg.coil)}."
            )
        ci, cm = coil_sources(cfg.coil["src"], objects=parse_objects(str(cfg.coil.get("objects", "")) or None))
        coil = (ci * 255).round().to(torch.uint8)[:, None], (cm * 255).round().to(torch.uint8)[:, None]
    train_bank = bank
    if int(tex["scenes"]) > 0:  # cluttered scenes of the training objects (and COIL ones), half each
        from ..data.perturb import scene_backgrounds

        pools = [(ti.flatten(0, 1), tm.flatten(0, 1))] + ([(coil[0][:, 0], coil[1][:, 0])] if coil else [])
        n = int(tex["scenes"])
        shares = [n // len(pools)] * len(pools)
        shares[0] += n % len(pools)
        scenes = [
            scene_backgrounds(bank, im, m, k, seed=seed + 7 + i) for i, ((im, m), k) in enumerate(zip(pools, shares))
        ]
        train_bank = torch.cat([bank, *scenes])
        log(f"texture bank: {len(bank)} textures + {n} cluttered scenes of training objects")
    train_pairs = RandomisedPairs(
        ti, tm, mc.R, mc.image_size, pert, train_bank, seed + stream, int(sign), bool(src["inplane"]), cfg.every_rot
    )
    if coil is not None:
        coil_pairs = RandomisedPairs(*coil, mc.R, mc.image_size, pert, train_bank, seed + 1 + stream, 1, True, 1)
        train_pairs = MixedPairs(  # type: ignore[assignment]  # the same sample() interface
            [(train_pairs, 1 - float(cfg.coil.get("share", 0.5))), (coil_pairs, float(cfg.coil.get("share", 0.5)))]
        )
        log(f"randomised pairs: {len(coil[0])} COIL sources mixed in at share {cfg.coil.get('share', 0.5)}")
    if cfg.rendered_scenes:
        from ..data.scenes import SceneViews

        rs = {**SECTIONS["rendered_scenes"](), **cfg.rendered_scenes}
        unknown = sorted(set(rs) - {"src", "share"})
        if unknown or not rs["src"]:
            raise CirclatError(
                f"rendered_scenes needs src (a `circlat data scenes` folder) and share; got {sorted(rs)}."
            )
        views = SceneViews(rs["src"], mc.image_size, mc.channels, pert, seed + 2 + stream, progress=progress)
        share = float(rs["share"])
        train_pairs = MixedPairs([(train_pairs, 1 - share), (views, share)])  # type: ignore[assignment]
        log(f"randomised pairs: {len(views)} rendered scene views mixed in at share {share}")
    vi, vm = sources(val_idx)  # validation keeps the bank without scenes: comparable across stages
    val = RandomisedPairs(vi, vm, mc.R, mc.image_size, ROBOT, bank, seed + 12345, int(sign), True, 1)
    x, y, r, _, _ = val.sample(256)
    return train_pairs, (x, y, r)


class MixedPairs:
    """Batches drawn from several randomised pair samplers in fixed shares."""

    def __init__(self, parts):
        self.parts = parts

    def sample(self, b: int) -> tuple:
        sizes = [int(round(b * w)) for _, w in self.parts]
        sizes[0] += b - sum(sizes)
        got = [smp.sample(n) for (smp, _), n in zip(self.parts, sizes) if n > 0]
        cat = lambda i: torch.cat([g[i] for g in got])  # noqa: E731
        pair = lambda i, j: torch.cat([g[i][j] for g in got])  # noqa: E731
        return cat(0), cat(1), cat(2), (pair(3, 0), pair(3, 1)), (pair(4, 0), pair(4, 1))


@torch.no_grad()
def randomised_eval(model: ForwardNetwork, val) -> dict:
    from ..angles import shift_to_angle
    from ..inverse import inverse_estimate
    from ..metrics import angle_error_summary

    x, y, r = val
    dev = next(model.parameters()).device
    res = inverse_estimate(model.encode(x.to(dev)).cpu(), model.encode(y.to(dev)).cpu())
    return angle_error_summary(shift_to_angle(r.numpy(), model.cfg.R), res.yaw)


class Objective(torch.nn.Module):
    """One training step's loss as a module (DistributedDataParallel wraps modules): eq. 6 with the
    shift-consistency term (:func:`forward_loss`), or the mask head alone (:func:`mask_loss`)."""

    def __init__(self, model: ForwardNetwork, weights: LossWeights, mask_only: bool = False):
        super().__init__()
        self.model, self.weights, self.mask_only = model, weights, mask_only

    def forward(self, x, y, r, masks=None, clean=None, teacher_weight: float = 0.0) -> dict:
        if self.mask_only:
            return mask_loss(self.model, torch.cat([x, y]), torch.cat(masks), self.weights)
        if masks is None:
            return forward_loss(self.model, x, y, r, self.weights)
        return forward_loss(
            self.model, x, y, r, self.weights, targets=clean, masks=masks, teacher_weight=teacher_weight
        )


def start_ranks(cfg: TrainConfig, log) -> tuple:
    """The device and the ranks (one process, or every rank under ``torchrun``), and the precision's
    context: (ranks, device, autocast context)."""
    from contextlib import AbstractContextManager, nullcontext

    from . import distributed

    if cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    device = cfg.device
    if device.startswith("cuda") and not torch.cuda.is_available():
        log("warning: CUDA is not available; training on the CPU.")
        device = "cpu"
    if cfg.precision not in ("fp32", "bf16"):
        raise CirclatError(f"precision {cfg.precision!r}: use fp32 or bf16 (mixed precision on CUDA).")
    ranks = distributed.setup(device)
    device = ranks.device
    if ranks.distributed and ranks.main:
        log(
            f"distributed: {ranks.world} ranks ({'NCCL' if device.startswith('cuda') else 'gloo'}), "
            f"batch {cfg.batch_size} per rank = {cfg.batch_size * ranks.world} pairs per step"
        )
    amp: AbstractContextManager = nullcontext()
    if cfg.precision == "bf16":
        if device.startswith("cuda"):
            amp = torch.autocast("cuda", dtype=torch.bfloat16)
        elif ranks.main:
            log("warning: precision bf16 is for CUDA; training in fp32 on the CPU.")
    return ranks, device, amp


def split_objects(cfg: TrainConfig, ps: PoseSet, log) -> tuple:
    """(train, validation, test object indices, the validation's name in the log): the fold's test
    objects, and ``val_objects`` held out of its training objects (else validation is on the test
    objects, and the log says so)."""
    train_idx, test_idx = ps.split(cfg.fold)
    val_idx = test_idx
    if cfg.val_objects:
        if cfg.val_objects >= len(train_idx):
            raise CirclatError(
                f"val_objects {cfg.val_objects}: fold {cfg.fold} has only {len(train_idx)} training objects; "
                "hold out fewer."
            )
        train_idx, val_idx = train_idx[: -cfg.val_objects], train_idx[-cfg.val_objects :]
    else:
        log(
            "no validation split (val_objects 0): the periodic E_2pi / E_pi are on the test objects, "
            "labelled so; set val_objects: N to hold N training objects out instead"
        )
    return train_idx, val_idx, test_idx, "val" if cfg.val_objects else "test objects"


def build_model(
    cfg: TrainConfig, ps: PoseSet, mc: ModelConfig, train_idx, resume: bool, device: str, log
) -> tuple[ForwardNetwork, list]:
    """The forward network of ``mc`` (the polar preset's sign detected on the training objects), its
    weights from ``init_from`` for a later stage (``train_only``), and the parameters the stage trains."""
    if mc.preset == "polar" and "polar_sign" not in cfg.model and not resume:
        mc.polar_sign = detect_polar_sign(mc, ps, train_idx, cfg.seed)
        log(
            f"polar preset: pose index turns {'counter-' if mc.polar_sign > 0 else ''}clockwise in the image "
            f"(polar_sign={mc.polar_sign}, detected on training objects)"
        )
    if cfg.train_only not in ("", "mask", "polar"):
        raise CirclatError(
            f"train_only {cfg.train_only!r}: use '' (train everything), 'mask' (the mask head) or 'polar' "
            "(everything but the mask head)."
        )
    if cfg.rendered_scenes and cfg.train_only != "mask":
        raise CirclatError("rendered_scenes trains the mask head only: set train_only: mask.")
    if cfg.train_only and (mc.preset != "centred" or not cfg.perturb or not cfg.init_from):
        frozen = "the frozen rest of the model" if cfg.train_only == "mask" else "the frozen mask head"
        raise CirclatError(
            f"train_only: {cfg.train_only} needs model.preset centred, perturb (masks come from the "
            f"randomised pairs) and init_from ({frozen})."
        )
    model = ForwardNetwork(mc).to(device)
    if cfg.init_from:  # (on --resume the weights are then replaced by the checkpoint's below)
        load_initial(model, cfg.init_from, mask_only=cfg.train_only == "mask", log=log)
    if cfg.train_only == "mask":
        params = list(model.encoder.get_submodule("mask").parameters())
    elif cfg.train_only == "polar":
        params = [p for n, p in model.named_parameters() if not n.startswith("encoder.mask.")]
    else:
        params = list(model.parameters())
    return model, params


def set_train_mode(model: ForwardNetwork, train_only: str) -> None:
    """Training mode for what the stage trains; the frozen parts keep their BatchNorm statistics."""
    model.train()
    if train_only == "mask":
        model.requires_grad_(False).eval()
        model.encoder.get_submodule("mask").requires_grad_(True).train()
    elif train_only == "polar":
        model.encoder.get_submodule("mask").requires_grad_(False).eval()


def resume_from(out: Path, model: ForwardNetwork, opt, log) -> tuple[int, list, float]:
    """The weights and optimizer state of the checkpoint at ``out``: (step, history, seconds trained)."""
    ck = read_checkpoint(out)
    model.load_state_dict(ck["state_dict"])
    if "optimizer" in ck:
        opt.load_state_dict(ck["optimizer"])
    log(f"resumed {out} at step {int(ck['step'])}")
    return int(ck["step"]), list(ck["meta"].get("history", [])), float(ck["meta"].get("train_seconds", 0.0))


def run_meta(cfg: TrainConfig, ps: PoseSet, model: ForwardNetwork, splits: tuple, world: int) -> dict:
    """What the checkpoint says of the run: data, fold, the objects of each split, size."""
    train_idx, val_idx, test_idx, _ = splits
    label = cfg.label or (ps.meta.get("camera") or (f"Iter {cfg.fold + 1}" if len(ps.folds) > 1 else ps.name))
    return {
        "dataset": ps.name,
        "data": str(cfg.data),
        "fold": cfg.fold,
        "label": label,
        "camera": ps.meta.get("camera"),
        "train_objects": [ps.objects[i] for i in train_idx],
        "test_objects": [ps.objects[i] for i in test_idx],
        "poses": ps.n_poses,
        "val_objects": [ps.objects[i] for i in val_idx],
        "validated_on": "held-out training objects" if cfg.val_objects else "test objects (val_objects 0)",
        "parameters": parameter_count(model),
        "world_size": world,
    }


class Schedule:
    """The share of the run done (steps or wall time, whichever runs out first, so budgeted runs still
    anneal: rank 0's clock rules), and what follows it: the learning rate and the teacher's weight."""

    def __init__(self, cfg: TrainConfig):
        self.cfg = cfg
        self.wall_share = 0.0  # rank 0's share of max_minutes used

    def progress(self, step: int) -> float:
        frac = step / self.cfg.steps
        return max(frac, self.wall_share) if self.cfg.max_minutes else frac

    def lr(self, step: int) -> float:
        if self.cfg.lr_schedule == "constant":
            return self.cfg.lr
        return self.cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(self.progress(step), 1.0))))

    def teacher_weight(self, step: int) -> float:
        """The true mask's weight in placing the polar grid: 1 until ``teacher[0]``, fading to 0 at ``teacher[1]``."""
        t0, t1 = (float(v) for v in self.cfg.teacher)
        frac = self.progress(step)
        return 1.0 if frac < t0 else max(0.0, (t1 - frac) / max(1e-9, t1 - t0))


class Batches:
    """Each step's loss on a fresh batch: randomised pairs (``perturb``: offset, scale, light,
    backgrounds, with masks) or the pose set's clean pairs with the shared ``augment``."""

    def __init__(
        self,
        cfg: TrainConfig,
        ps: PoseSet,
        mc: ModelConfig,
        splits: tuple,
        step: int,
        stream: int,
        log,
        progress: bool = True,
    ):
        train_idx, val_idx, _, _ = splits
        self.cfg = cfg
        self.sampler = PairSampler(ps, train_idx, cfg.every_rot, seed=cfg.seed + step + stream)
        self.randomised = self.val_pairs = None
        if cfg.perturb:
            self.randomised, self.val_pairs = build_randomised(
                cfg, ps, mc, train_idx, val_idx, cfg.seed + step, log, stream, progress
            )
        self.gen = torch.Generator().manual_seed(cfg.seed + step + stream)

    def loss(self, objective, device: str, teacher_weight: float, amp) -> dict:
        cfg = self.cfg
        if self.randomised is not None:
            x, y, rr, masks, clean = self.randomised.sample(cfg.batch_size)
            mv = lambda t: tuple(v.to(device) for v in t)  # noqa: E731
            with amp:
                return objective(
                    x.to(device),
                    y.to(device),
                    rr.to(device),
                    masks=mv(masks),
                    clean=mv(clean),
                    teacher_weight=teacher_weight,
                )
        xa, xb, r = self.sampler.sample(cfg.batch_size)
        x, y = augment_pair(to_tensor(xa).to(device), to_tensor(xb).to(device), cfg.augment, self.gen)
        with amp:
            return objective(x, y, torch.from_numpy(r).to(device))


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True, log=print) -> Path:
    """Run training; returns the checkpoint path. Validation numbers go into the checkpoint's history.

    Under ``torchrun`` (:mod:`.distributed`) every rank runs this: each samples its own pairs
    (``batch_size`` per rank), gradients are averaged by DistributedDataParallel, rank 0 logs,
    validates and writes the checkpoints, and at the end all ranks are checked to hold identical
    weights."""
    from . import distributed
    from .evaluate import quick_inverse_eval

    ranks, device, amp = start_ranks(cfg, log)
    if not ranks.main:
        log, progress = (lambda *a, **k: None), False
    torch.manual_seed(cfg.seed)
    ps = load_data(cfg)
    mc = build_model_config(cfg, ps)
    ps = ps.resized(mc.image_size, mc.channels)
    splits = split_objects(cfg, ps, log)
    train_idx, val_idx, _, val_name = splits
    weights = LossWeights(**cfg.loss)
    model, params = build_model(cfg, ps, mc, train_idx, resume, device, log)
    opt = torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    out = Path(cfg.out)
    step, history, elapsed0 = resume_from(out, model, opt, log) if resume and out.exists() else (0, [], 0.0)
    stream = ranks.rank * distributed.SEED_STRIDE  # each rank its own pairs; rank 0 = single-process stream
    batches = Batches(cfg, ps, mc, splits, step, stream, log, progress)
    objective: torch.nn.Module = Objective(model, weights, mask_only=cfg.train_only == "mask")
    if ranks.distributed:
        from torch.nn.parallel import DistributedDataParallel

        objective = DistributedDataParallel(objective, device_ids=[device] if device.startswith("cuda") else None)
    meta = run_meta(cfg, ps, model, splits, ranks.world)
    tcfg = asdict(cfg)
    schedule = Schedule(cfg)
    t0 = time.perf_counter()
    total = cfg.steps if cfg.steps < 10**6 else None
    bar = tqdm(total=total, initial=step, disable=not progress, desc="train", dynamic_ncols=True)
    running: dict[str, float] = {}
    stop_now = 0.0  # rank 0's word: max_minutes are up
    set_train_mode(model, cfg.train_only)
    while step < cfg.steps:
        if cfg.max_minutes:
            minutes = (time.perf_counter() - t0) / 60
            schedule.wall_share, stop_now = distributed.from_main(
                [(elapsed0 / 60 + minutes) / cfg.max_minutes, float(minutes >= cfg.max_minutes)], ranks
            )
        for g in opt.param_groups:
            g["lr"] = schedule.lr(step)
        parts = batches.loss(objective, device, schedule.teacher_weight(step), amp)
        opt.zero_grad(set_to_none=True)
        parts["loss"].backward()
        opt.step()
        step += 1
        for k, v in parts.items():
            fv = float(v.detach())
            running[k] = 0.9 * running.get(k, fv) + 0.1 * fv
        bar.update(1)
        bar.set_postfix({k: f"{v:.4f}" for k, v in running.items()})
        done = step >= cfg.steps
        timed_out = (cfg.max_minutes is not None and stop_now > 0) or (
            cfg.stop_after is not None and step >= cfg.stop_after
        )
        if (step % cfg.eval_every == 0 or done or timed_out) and ranks.main:
            model.eval()
            val = (
                randomised_eval(model, batches.val_pairs)
                if batches.val_pairs is not None
                else quick_inverse_eval(model, ps, val_idx, cfg.every_rot)
            )
            set_train_mode(model, cfg.train_only)
            history.append(
                {
                    "step": step,
                    "time": round(elapsed0 + time.perf_counter() - t0, 2),
                    **{k: round(v, 6) for k, v in running.items()},
                    "val_E_2pi": round(val["E_2pi"], 6),
                    "val_E_pi": round(val["E_pi"], 6),
                }
            )
            bar.write(
                f"step {step}: loss {running['loss']:.4f}  {val_name} E_2pi {val['E_2pi']:.4f}  E_pi {val['E_pi']:.4f}"
            )
        if (step % cfg.ckpt_every == 0 or done or timed_out) and ranks.main:
            meta.update(history=history, train_seconds=elapsed0 + time.perf_counter() - t0)
            save_checkpoint(out, model, tcfg, step, opt, meta)
        if timed_out:
            bar.write(f"stopping at step {step} (max_minutes {cfg.max_minutes}, stop_after {cfg.stop_after})")
            break
    bar.close()
    if ranks.distributed:
        digests = distributed.check_identical(model, ranks)  # the saved weights: rank 0's, buffers synced
        log(f"distributed: all {ranks.world} ranks hold identical weights (sha256 {digests[0][:16]})")
        distributed.shutdown(ranks)
    return out
