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

"""Self-describing checkpoints: the file format (the model's input preparation is in
:mod:`.preprocess`, the inference side in :mod:`.estimator`).

A checkpoint is a plain dict (loadable with ``torch.load(weights_only=True)``):
``format``, ``model_config`` (a :class:`ModelConfig` dict: the architecture, R, input size,
channels, normalisation, preset, and ``inference``, how it is run; files written before the two were
apart keep the inference settings flat and still load), ``train_config``, ``state_dict``, ``step``,
``optimizer`` (optional) and ``meta`` (dataset, split, history). The file alone is enough to run the node.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import torch

from .atomic import atomic_file
from .errors import CirclatError
from .model import INFERENCE_FIELDS, ForwardNetwork, ModelConfig

FORMAT = "ros2_circlat/checkpoint-1"


def save_checkpoint(
    path,
    model: ForwardNetwork,
    train_config: dict | None = None,
    step: int = 0,
    optimizer: torch.optim.Optimizer | None = None,
    meta: dict | None = None,
    half: bool = False,
    encoder_only: bool = False,
) -> None:
    """Write atomically (temporary name, then rename). ``half`` stores float16 weights (shipping);
    ``encoder_only`` leaves the decoder out: the inverse network (eq. 7, the node) needs only the
    encoder, and the fast preset's decoder is more than half its weights."""
    sd = {
        k: (v.half() if half and v.is_floating_point() else v).cpu()
        for k, v in model.state_dict().items()
        if not (encoder_only and k.startswith("decoder."))
    }
    ckpt = {
        "format": FORMAT,
        "encoder_only": bool(encoder_only),
        "model_config": model.cfg.to_dict(),
        "train_config": train_config or {},
        "state_dict": sd,
        "step": int(step),
        "meta": meta or {},
    }
    if optimizer is not None:
        ckpt["optimizer"] = optimizer.state_dict()
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def checkpoint_file(path) -> Path:
    """``path``, or for a bare file name that is no file here but a shipped model
    (``circlat_tabletop.pt``, models/README.md) the shipped file."""
    path = Path(path)
    if not path.exists() and path.parent == Path(".") and path.suffix == ".pt":
        from .resources import shipped_file

        shipped = shipped_file("models", path.name)
        return shipped if shipped.is_file() else path
    return path


def read_checkpoint(path) -> dict:
    """The checkpoint dict of ``path`` (:func:`checkpoint_file`: a shipped model's bare name too)."""
    path = checkpoint_file(path)
    if path.is_dir():
        raise CirclatError(f"checkpoint {path} is a directory; pass the .pt file itself.")
    if not path.is_file():
        raise CirclatError(f"checkpoint {path} does not exist.")
    if path.stat().st_size == 0:
        raise CirclatError(f"checkpoint {path} is empty (0 bytes): an interrupted copy or write?")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:  # weights_only refused an object: never advise loading it anyway
        import re

        m = re.search(r"GLOBAL ([\w.]+)", str(e))
        raise CirclatError(
            f"checkpoint {path} holds Python objects beyond tensors and plain data"
            f"{' (' + m.group(1) + ')' if m else ''}; it was not loaded, since unpickling them could run code. "
            "Only a file you trust should be re-saved as a ros2_circlat checkpoint (circlat export)."
        ) from None
    except Exception as e:  # torch raises many kinds for a corrupt file
        what = str(e).strip() or "no detail"
        raise CirclatError(f"checkpoint {path} cannot be read ({type(e).__name__}: {what[:200]}).") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CirclatError(f"{path} is not a ros2_circlat checkpoint (missing format {FORMAT!r}).")
    return ckpt


def load_checkpoint(path, device: str = "cpu") -> tuple[ForwardNetwork, dict]:
    """Rebuild the forward network from the checkpoint alone; returns (model in eval mode, ckpt).

    An encoder-only checkpoint (``circlat export --encoder-only``) gives a network whose
    ``has_decoder`` is False: its decoder is not the trained one, and ``forward`` refuses to run."""
    ckpt = read_checkpoint(path)
    encoder_only = bool(ckpt.get("encoder_only", False))
    try:
        model = ForwardNetwork(ModelConfig.from_dict(ckpt.get("model_config")))
    except CirclatError as e:
        raise CirclatError(f"checkpoint {path}: {e}") from None
    state = ckpt.get("state_dict")
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CirclatError(
            f"checkpoint {path}: its state_dict is a {type(state).__name__}, not a mapping of names to tensors."
        )
    try:
        sd = {k: v.float() if v.is_floating_point() else v for k, v in state.items()}
        missing, unexpected = model.load_state_dict(sd, strict=False)
        if encoder_only:
            missing = [k for k in missing if not k.startswith("decoder.")]
        if missing or unexpected:
            raise RuntimeError(f"missing {missing[:3]}, unexpected {unexpected[:3]}")
    except (KeyError, RuntimeError, TypeError) as e:
        raise CirclatError(f"checkpoint {path} does not match its model config: {str(e)[:300]}") from None
    model.has_decoder = not encoder_only
    bad = [k for k, v in sd.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise CirclatError(
            f"checkpoint {path} has non-finite weights in {len(bad)} tensors (first: {bad[0]}); "
            "it would publish NaN: retrain or pick an earlier checkpoint."
        )
    return model.to(device).eval(), ckpt


_BOOLS = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


def export_checkpoint(
    src,
    dst,
    settings: dict[str, str] | None = None,
    half: bool = False,
    encoder_only: bool = False,
    calibration: dict | None = None,
) -> tuple[int, int]:
    """A training checkpoint -> a shippable one: no optimizer state, optionally float16 weights, no
    decoder (``encoder_only``: all the node needs) and inference settings (``INFERENCE_FIELDS``,
    values as text). Returns (bytes written, training step)."""
    model, ck = load_checkpoint(src)
    as_is = calibration is not None and not settings and not half and not encoder_only
    values: dict = {}
    for k, v in (settings or {}).items():
        if k not in INFERENCE_FIELDS:
            raise CirclatError(f"export can set {', '.join(INFERENCE_FIELDS)}; got {k!r}.")
        kind = type(getattr(model.cfg.inference, k))
        try:
            if kind is bool:  # bool("false") is True: read the words
                if str(v).strip().lower() not in _BOOLS:
                    raise ValueError(v)
                values[k] = _BOOLS[str(v).strip().lower()]
            else:
                values[k] = kind(v)
        except ValueError:
            raise CirclatError(f"export {k}={v!r}: {k} needs a {kind.__name__}.") from None
    # the settings' own checks (e.g. mask_rotations in 1, 2, 4); the encoder shares this config
    model.cfg.inference = model.cfg.with_inference(**values).inference
    encoder_only = encoder_only or not model.has_decoder
    meta = ck.get("meta")
    if as_is and calibration is not None:
        # the calibration alone: the file as it is (its format, its config) with the maps in its meta
        add_calibration(src, dst, calibration)
        return Path(dst).stat().st_size, int(ck.get("step", 0))
    save_checkpoint(dst, model, ck.get("train_config"), ck.get("step", 0), None, meta, half, encoder_only)
    if calibration is not None:
        add_calibration(dst, dst, calibration)
    return Path(dst).stat().st_size, int(ck.get("step", 0))


def add_calibration(src, dst, calibration: dict) -> None:
    """``src`` with ``calibration`` (``circlat bench calibrate``'s calibration.json: its ``maps``, the
    pipeline's :class:`~.pipeline.Calibration`) in its meta, written atomically to ``dst``; every other
    byte of meaning (weights, config, format) as it was."""
    maps = calibration.get("maps")
    if not isinstance(maps, dict) or not all(
        isinstance(v, dict) and all(isinstance(v.get(k), float) for k in ("a", "b")) for v in maps.values()
    ):
        raise CirclatError("--calibration: not a calibration.json of circlat bench calibrate (maps with a and b).")
    ckpt = read_checkpoint(src)
    ckpt["meta"] = {
        **(ckpt.get("meta") or {}),
        "calibration": maps,
        "calibration_source": str(calibration.get("source", "")),
    }
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    with atomic_file(dst) as f:
        f.write(buf.getvalue())
