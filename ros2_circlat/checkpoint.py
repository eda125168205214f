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

"""Self-describing checkpoints and the inference-side :class:`Estimator`.

A checkpoint is a plain dict (loadable with ``torch.load(weights_only=True)``):
``format``, ``model_config`` (a :class:`ModelConfig` dict: R, input size, channels,
normalisation, preset), ``train_config``, ``state_dict``, ``step``, ``optimizer`` (optional) and
``meta`` (dataset, split, history). The file alone is enough to run the node.
"""
from __future__ import annotations

import io
import os
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from .atomic import atomic_file
from .errors import CirclatError
from .inverse import InverseResult, inverse_estimate
from .model import ForwardNetwork, ModelConfig

FORMAT = "ros2_circlat/checkpoint-1"


def save_checkpoint(path, model: ForwardNetwork, train_config: dict | None = None, step: int = 0,
                    optimizer: torch.optim.Optimizer | None = None, meta: dict | None = None,
                    half: bool = False) -> None:
    """Write atomically (temporary name, then rename). ``half`` stores float16 weights (shipping)."""
    sd = {k: (v.half() if half and v.is_floating_point() else v).cpu() for k, v in model.state_dict().items()}
    ckpt = {"format": FORMAT, "model_config": model.cfg.to_dict(), "train_config": train_config or {},
            "state_dict": sd, "step": int(step), "meta": meta or {}}
    if optimizer is not None:
        ckpt["optimizer"] = optimizer.state_dict()
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def read_checkpoint(path) -> dict:
    path = Path(path)
    if path.is_dir():
        raise CirclatError(f"checkpoint {path} is a directory; pass the .pt file itself.")
    if not path.is_file():
        raise CirclatError(f"checkpoint {path} does not exist.")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a corrupt file
        raise CirclatError(f"checkpoint {path} cannot be read ({type(e).__name__}: {str(e)[:200]}).") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CirclatError(f"{path} is not a ros2_circlat checkpoint (missing format {FORMAT!r}).")
    return ckpt


def load_checkpoint(path, device: str = "cpu") -> tuple[ForwardNetwork, dict]:
    """Rebuild the forward network from the checkpoint alone; returns (model in eval mode, ckpt)."""
    ckpt = read_checkpoint(path)
    try:
        model = ForwardNetwork(ModelConfig.from_dict(ckpt["model_config"]))
        sd = {k: v.float() if v.is_floating_point() else v for k, v in ckpt["state_dict"].items()}
        model.load_state_dict(sd)
    except (KeyError, RuntimeError, TypeError) as e:
        raise CirclatError(f"checkpoint {path} does not match its model config: {str(e)[:300]}") from None
    bad = [k for k, v in sd.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise CirclatError(f"checkpoint {path} has non-finite weights in {len(bad)} tensors (first: {bad[0]}); "
                           "it would publish NaN: retrain or pick an earlier checkpoint.")
    return model.to(device).eval(), ckpt


def square_crop(img: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """The part of the image the model sees: the centred square (``center_crop``) or all of it."""
    h, w = img.shape[:2]
    if cfg.input_fit == "center_crop" and h != w:
        s = min(h, w)
        y0, x0 = (h - s) // 2, (w - s) // 2
        return img[y0:y0 + s, x0:x0 + s]
    return img


def fit_image(img: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """Any uint8 image (h, w), (h, w, 1|3|4) -> the model's (size, size, channels) uint8 input.

    Colour images are RGB(A) order. Grey models take luminance; RGB models replicate grey.
    """
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] == 4:
        img = img[:, :, :3]
    if cfg.channels == 1 and img.shape[2] == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)[:, :, None]
    elif cfg.channels == 3 and img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    img = square_crop(img, cfg)
    if img.shape[0] != cfg.image_size or img.shape[1] != cfg.image_size:
        shrink = img.shape[0] > cfg.image_size
        img = cv2.resize(np.ascontiguousarray(img), (cfg.image_size, cfg.image_size),
                         interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        if img.ndim == 2:
            img = img[:, :, None]
    return np.ascontiguousarray(img)


def to_tensor(batch_uint8: np.ndarray) -> torch.Tensor:
    """(b, h, w, c) uint8 -> (b, c, h, w) float in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(batch_uint8)).permute(0, 3, 1, 2).float().div_(255.0)


class Estimator:
    """The inverse network on raw images: fit to the checkpoint's input, encode, eq. 7."""

    def __init__(self, checkpoint: str | os.PathLike | None, device: str = "cpu", ambiguity_margin: float = 0.05,
                 model: ForwardNetwork | None = None):
        if model is None:
            self.model, self.ckpt = load_checkpoint(checkpoint, device)
        else:  # an in-memory model (benchmarks, the untrained control)
            self.model, self.ckpt = model.to(device).eval(), {}
        self.cfg = self.model.cfg
        self.device = device
        self.ambiguity_margin = ambiguity_margin
        # the confidence reads the similarities at the temperature the shift-consistency loss used
        self.temperature = float((self.ckpt.get("train_config") or {}).get("loss", {}).get("temperature", 0.1))

    @property
    def R(self) -> int:
        return self.cfg.R

    @torch.inference_mode()
    def encode(self, images, timings: dict | None = None) -> np.ndarray:
        """A list/array of uint8 images (any size, grey/RGB/RGBA) -> latents (b, R).
        ``timings`` (optional) receives preprocess_ms and encode_ms."""
        t0 = time.perf_counter()
        images = [np.asarray(im) for im in images]
        x = to_tensor(np.stack([fit_image(im, self.cfg) for im in images])).to(self.device)
        t1 = time.perf_counter()
        if self.cfg.preset == "centred" and self.cfg.zoom > 0:
            x = self._zoomed(images, x)
        z = self.model.encode(x).cpu().numpy()
        if timings is not None:
            timings["preprocess_ms"] = (t1 - t0) * 1e3
            timings["encode_ms"] = (time.perf_counter() - t1) * 1e3
        return z

    def _zoomed(self, images, x):
        """The centred preset's second pass: find the object at the model's input size, then cut it out
        of the original image (full resolution) at a fixed size relative to its mask radius."""
        from .imaging import crop_square

        _, _, centre, radius = self.model.encoder(self.model.normalise(x), aux=True)
        out = []
        for im, c, r in zip(images, centre.cpu().numpy(), radius.cpu().numpy()):
            sq = square_crop(im, self.cfg)
            S = sq.shape[0]
            side = max(8.0, self.cfg.zoom * float(r) * S)
            out.append(fit_image(crop_square(sq, (c[0] + 1) * S / 2 - 0.5, (c[1] + 1) * S / 2 - 0.5, side), self.cfg))
        return to_tensor(np.stack(out)).to(self.device)

    def estimate(self, reference_images, current_images) -> InverseResult:
        z = self.encode(list(reference_images) + list(current_images))
        n = len(z) // 2
        return inverse_estimate(z[:n], z[n:], ambiguity_margin=self.ambiguity_margin, temperature=self.temperature)
