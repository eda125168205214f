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

"""The inverse network on raw images (eq. 7): :class:`Estimator` loads a checkpoint, fits each image
to the model's input (:mod:`.preprocess`), encodes and compares the latents."""

from __future__ import annotations

import copy
import dataclasses
import os
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import torch

from .checkpoint import load_checkpoint
from .errors import CirclatError
from .inverse import AMBIGUITY_MARGIN, InverseResult, inverse_estimate
from .model import CentredPolarEncoder, ForwardNetwork
from .preprocess import fit_image, to_tensor

SECOND_BELOW, SECOND_MARGIN = 0.5, 0.1  # second_opinion: asked below this confidence, taken when surer by this
# the inference settings a second opinion runs with, the asking model's
SHARED_INFERENCE = ("mask_rotations", "placement_search", "verify_candidates", "verify_fourier_mellin", "verify_window")
HEAD_ROTATIONS = 4  # object_probability: the mask head over all four quarter turns (docs/experiments.md,
# "GrabCut seeded by the mask head": one turn left 5 % of table-top views' masks under IoU 0.5, four 3 %)


class Estimator:
    """The inverse network on raw images: fit to the checkpoint's input, encode, eq. 7."""

    def __init__(
        self,
        checkpoint: str | os.PathLike | None,
        *,
        device: str = "cpu",
        inference: Mapping[str, object] | None = None,
        ambiguity_margin: float = AMBIGUITY_MARGIN,
        model: ForwardNetwork | None = None,
        trace: bool = True,
        runtime: str = "torch",
        parallel_pair: bool = False,
        second_opinion: str | os.PathLike | None = None,
    ):
        """``inference``: inference settings over the checkpoint's (:class:`~.model.InferenceSettings`;
        a name absent keeps the checkpoint's value), checked as the config checks them: e.g.
        ``mask_rotations`` (1, 2, 4: the centred preset's test-time augmentation of the mask head),
        ``placement_search`` (1, 9, 27, 75 candidate grid placements per view, searched by eq. 7; then
        :meth:`encode` returns (b, K, R) latents), ``verify_candidates`` (0 = off, 1-16: eq. 7's highest
        peaks checked by registering the two views, :mod:`.registration`; it acts on pairs) and its
        options ``verify_fourier_mellin``, ``verify_window``.

        ``trace``: run the encoder as a TorchScript trace (:func:`traced_encoder`; the same numbers to
        float rounding; :attr:`traced` says whether it took, :attr:`trace_variant` which) instead of op
        by op from Python.

        ``second_opinion``: another checkpoint (a path or a shipped model's bare name, run with this
        model's inference settings in effect: an accurate export asks on the accurate path) that
        :meth:`estimate` asks about the pairs this model is unsure of (confidence under
        :data:`SECOND_BELOW`); its answer is taken where it is surer by :data:`SECOND_MARGIN`
        (:func:`second_opinion`).

        ``runtime``: ``torch`` (the trace, or eager) or ``onnx``: the same encoder exported to ONNX and
        run by ONNX Runtime on the CPU (:func:`onnx_encoder`; an optional dependency).

        ``parallel_pair``: a batch of two or more images is encoded as two halves on two threads at
        once (this one and a helper), each with torch's intra-op threads: both runtimes run their
        graph without the GIL, so on a 2-core machine with one intra-op thread a pair costs about
        the time of one image instead of two. The latents are the unsplit ones to float rounding (a
        batch of one takes other kernels than a batch of two)."""
        if runtime not in RUNTIMES:
            raise CirclatError(f"runtime={runtime!r}; use one of {', '.join(RUNTIMES)}.")
        if model is None:
            self.model, self.ckpt = load_checkpoint(checkpoint, device)
        else:  # an in-memory model (benchmarks, the untrained control)
            self.model, self.ckpt = copy.deepcopy(model).to(device).eval() if inference else model.to(device).eval(), {}
        self.cfg = self.model.cfg
        given = dict(inference or {})
        if given:  # checked as the config checks them; the encoder shares this config
            self.cfg.inference = self.cfg.with_inference(**given).inference
        self.device = device
        self._ambiguity_margin = ambiguity_margin
        self.second: Estimator | None = None
        self.second_opinion = str(second_opinion or "")  # what was asked for, for the node's start-up line
        if second_opinion:
            try:
                self.second = Estimator(
                    second_opinion,
                    device=device,
                    ambiguity_margin=ambiguity_margin,
                    trace=trace,
                    runtime=runtime,
                    parallel_pair=parallel_pair,
                    inference={k: getattr(self.cfg.inference, k) for k in SHARED_INFERENCE},  # this model's
                )
            except CirclatError as e:
                raise CirclatError(f"second_opinion: {e}") from None
        # the confidence reads the similarities at the temperature the shift-consistency loss used
        self.temperature = float((self.ckpt.get("train_config") or {}).get("loss", {}).get("temperature", 0.1))
        self.runtime = runtime
        self._pool: ThreadPoolExecutor | None = None
        if parallel_pair:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="circlat-encode")
        self._encode: Callable[[torch.Tensor], torch.Tensor]
        if runtime == "onnx":
            self.traced, self.trace_variant = False, "onnx"
            self._encode = onnx_encoder(self.model, device)
        else:
            traced, self.trace_variant = traced_encoder(self.model, device) if trace else (None, "eager")
            self.traced = traced is not None
            self._encode = traced if traced is not None else self.model.encode_latents

    @property
    def R(self) -> int:
        return self.cfg.R

    @property
    def ambiguity_margin(self) -> float:
        return self._ambiguity_margin

    @ambiguity_margin.setter
    def ambiguity_margin(self, margin: float) -> None:  # the second opinion reads with the same margin
        self._ambiguity_margin = margin
        if self.second is not None:
            self.second.ambiguity_margin = margin

    @torch.inference_mode()
    def encode(self, images, timings: dict | None = None) -> np.ndarray:
        """A list/array of uint8 images (any size, grey/RGB/RGBA) -> latents (b, R), or (b, K, R) with a
        placement search (the own placement first; :meth:`~.model.ForwardNetwork.encode_latents`).
        ``timings`` (optional) receives preprocess_ms and encode_ms."""
        t0 = time.perf_counter()
        images = [np.asarray(im) for im in images]
        x = self._inputs(images)
        t1 = time.perf_counter()
        z = self._run_encoder(x).cpu().numpy()
        if timings is not None:
            timings["preprocess_ms"] = (t1 - t0) * 1e3
            timings["encode_ms"] = (time.perf_counter() - t1) * 1e3
        return z

    @torch.inference_mode()
    def encode_pair(
        self, reference_images, current_images, timings: dict | None = None, readout: dict | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Paired views -> (z_ref, z_cur), what eq. 7 compares: :meth:`encode` of each, or with
        ``verify_candidates`` the reference's one-pass latents and the current views' latents with
        their grids placed by registration onto the reference (:func:`~.registration.verified_latents`,
        run op by op). ``timings`` as :meth:`encode`'s (the registration counts as encoding).
        ``readout`` (optional) receives what :func:`~.inverse.inverse_estimate` needs beside the
        latents: with ``verify_window``, ``window`` and ``window_bins``; with ``verify_agreement``,
        ``agreement`` and ``half_turn_agreement`` (else nothing)."""
        ref, cur = list(reference_images), list(current_images)
        if not self.cfg.inference.verify_candidates:
            z = self.encode(ref + cur, timings)
            return z[: len(ref)], z[len(ref) :]
        from .registration import verified_latents, window_bins

        t0 = time.perf_counter()
        x = self.model.normalise(self._inputs(ref + cur))
        t1 = time.perf_counter()
        enc = self.model.encoder
        assert isinstance(enc, CentredPolarEncoder)  # InferenceSettings.check refuses verify_candidates otherwise
        n = len(ref)
        parts = [  # VERIFY_BATCH pairs at a time: larger batches are slower a pair on a CPU (memory)
            verified_latents(
                enc,
                x[i : min(i + VERIFY_BATCH, n)],
                x[n + i : n + min(i + VERIFY_BATCH, n)],
                self.cfg.inference.verify_candidates,
                self.cfg.inference.verify_fourier_mellin,
            )
            for i in range(0, n, VERIFY_BATCH)
        ]

        def joined(key: str) -> np.ndarray:
            return torch.cat([p[2][key] for p in parts]).cpu().numpy()

        if readout is not None and self.cfg.inference.verify_window:
            readout.update(window=joined("window"), window_bins=window_bins(self.cfg.R))
        if readout is not None and self.cfg.inference.verify_agreement:
            readout["agreement"] = joined("agreement").astype(np.float64)
            readout["half_turn_agreement"] = joined("half_turn_agreement").astype(np.float64)
        if timings is not None:
            timings["preprocess_ms"] = (t1 - t0) * 1e3
            timings["encode_ms"] = (time.perf_counter() - t1) * 1e3
        return torch.cat([p[0] for p in parts]).cpu().numpy(), torch.cat([p[1] for p in parts]).cpu().numpy()

    def _run_encoder(self, x: torch.Tensor) -> torch.Tensor:
        """The encoder on a batch: at once, or with ``parallel_pair`` its second half on the helper
        thread while this one encodes the first."""
        if self._pool is None or x.shape[0] < 2:
            return self._encode(x)
        h = x.shape[0] // 2
        second = self._pool.submit(self._encode_inference, x[h:])
        return torch.cat([self._encode(x[:h]), second.result()])

    def _encode_inference(self, x: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode():  # inference mode is per thread: the helper's own
            return self._encode(x)

    def close(self) -> None:
        """Stop the helper thread of ``parallel_pair`` (the estimator still encodes, on one thread)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if self.second is not None:
            self.second.close()

    def _inputs(self, images) -> torch.Tensor:
        """Images (any size, grey/RGB/RGBA uint8) -> the model's input (b, c, size, size) in [0, 1]."""
        return to_tensor(np.stack([fit_image(np.asarray(im), self.cfg) for im in images])).to(self.device)

    @property
    def has_mask_head(self) -> bool:
        """Whether the model finds the object itself (the object-centred preset's mask head)."""
        return isinstance(self.model.encoder, CentredPolarEncoder)

    def object_probability(self, image: np.ndarray, rotations: int = HEAD_ROTATIONS) -> np.ndarray:
        """The mask head's probability that each pixel is the object, at the image's own resolution:
        (h, w) float32 in [0, 1]; 0 outside the part of the frame the model sees (``input_fit``).
        The head sees the frame as the encoder does, over ``rotations`` quarter turns averaged
        (:meth:`~.model.CentredPolarEncoder.mask_probability`). What ``crop:=grabcut`` seeds GrabCut
        with where no ROI is given (:func:`~.grabcut.object_from_probability`)."""
        enc = self.model.encoder
        if not isinstance(enc, CentredPolarEncoder):
            raise CirclatError(f"the {self.cfg.preset} model has no mask head to find the object with.")
        img = np.asarray(image)
        with torch.inference_mode():
            x = self.model.normalise(self._inputs([img]))
            p = enc.mask_probability(x, rotations)[0, 0].float().cpu().numpy()
        h, w = img.shape[:2]
        if self.cfg.input_fit != "center_crop":
            return cv2.resize(p, (w, h), interpolation=cv2.INTER_LINEAR)
        s = min(h, w)
        full = np.zeros((h, w), np.float32)
        y0, x0 = (h - s) // 2, (w - s) // 2
        full[y0 : y0 + s, x0 : x0 + s] = cv2.resize(p, (s, s), interpolation=cv2.INTER_LINEAR)
        return full

    def warm_up(self) -> None:
        """Run the whole path on blank frames (a pair and a single image, three times each: the
        TorchScript executor profiles its first calls), so that the first real pair does not pay
        torch's lazy initialisation (hundreds of ms on a CPU): a node that is active answers its
        first pairs as fast as the later ones instead of dropping them."""
        blank = np.zeros((self.cfg.image_size, self.cfg.image_size, self.cfg.channels), np.uint8)
        for _ in range(3):
            z = self.encode([blank, blank])
            self.encode([blank])
            if self.cfg.inference.verify_candidates:
                self.encode_pair([blank], [blank])
        inverse_estimate(z[:1], z[1:], ambiguity_margin=self.ambiguity_margin, temperature=self.temperature)
        if self.second is not None:
            self.second.warm_up()

    def estimate(self, reference_images, current_images) -> InverseResult:
        """Eq. 7 on each pair (reference_images[i], current_images[i]); with ``second_opinion`` the
        pairs this model is unsure of answered by the surer of the two (:func:`second_opinion`)."""
        readout: dict = {}
        ref, cur = list(reference_images), list(current_images)
        z_ref, z_cur = self.encode_pair(ref, cur, readout=readout)
        res = inverse_estimate(
            z_ref,
            z_cur,
            ambiguity_margin=self.ambiguity_margin,
            temperature=self.temperature,
            observable_min=self.cfg.inference.observable_min,
            **readout,
        )
        if self.second is None:
            return res
        return second_opinion(self.second, ref, cur, res)


def second_opinion(second: Estimator, ref: list, cur: list, res: InverseResult) -> InverseResult:
    """``res`` (one model's :class:`InverseResult` of the pairs ``ref[i]``, ``cur[i]``) with the pairs
    whose confidence is under :data:`SECOND_BELOW` asked of ``second`` too, and answered by it where its
    confidence exceeds this model's by :data:`SECOND_MARGIN` (every field of the pair taken from it;
    ``second`` marks them). Why: the default's mask head and the table-top model's fail on different
    backgrounds, and each is sure where it is right (docs/experiments.md, "A second opinion")."""
    conf = np.asarray(res.confidence)
    out = copy.copy(res)
    out.second = np.zeros(len(conf), bool)
    ask = np.nonzero(conf < SECOND_BELOW)[0]
    if len(ask) == 0:
        return out
    r2 = second.estimate([ref[i] for i in ask], [cur[i] for i in ask])
    take = np.asarray(r2.confidence) > conf[ask] + SECOND_MARGIN
    rows = ask[take]
    if len(rows) == 0:
        return out
    for f in dataclasses.fields(InverseResult):
        mine, theirs = getattr(res, f.name), getattr(r2, f.name)
        if f.name == "second" or mine is None or theirs is None:
            continue
        v = np.array(mine, copy=True)
        v[rows] = np.asarray(theirs)[take]
        setattr(out, f.name, v)
    out.second[rows] = True
    return out


def grabcut_seed(seed: str, model: Estimator | None = None) -> Callable[[np.ndarray], np.ndarray] | None:
    """``crop:=grabcut``'s seed without an ROI (the node's ``grabcut_seed``): the mask head of the
    checkpoint ``seed`` (a path or a shipped model's bare name), or with ``"model"`` that of
    ``model`` (the estimating model); None (GrabCut in the frame's centre) where that model has no
    head. A ``seed`` checkpoint without a head raises :class:`CirclatError`."""
    if seed == "model":
        return model.object_probability if model is not None and model.has_mask_head else None
    try:
        est = Estimator(seed, trace=False)  # its head only: nothing to trace
    except CirclatError as e:
        raise CirclatError(f"grabcut_seed: {e}") from None
    if not est.has_mask_head:
        raise CirclatError(f"grabcut_seed {seed}: the {est.cfg.preset} model has no mask head to seed GrabCut with.")
    return est.object_probability


RUNTIMES = ("torch", "onnx")
VERIFY_BATCH = 8  # pairs per batch of the verified path (4-16 cost the least a pair on 2 cores)


class _Encode(torch.nn.Module):
    """``ForwardNetwork.encode`` as a module's forward, for tracing (``channels_last``: the input made
    NHWC first, for a model converted to channels-last)."""

    def __init__(self, model: ForwardNetwork, channels_last: bool = False):
        super().__init__()
        self.model = model
        self.channels_last = channels_last

    def forward(self, x01: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            x01 = x01.contiguous(memory_format=torch.channels_last)
        return self.model.encode_latents(x01)


def traced_encoder(model: ForwardNetwork, device: str = "cpu") -> tuple[torch.jit.ScriptModule | None, str]:
    """The encoder (normalisation included) as a TorchScript trace, or None where tracing fails (a
    warning names why; the caller then runs it eagerly).

    Why: eagerly, every one of the encoder's few dozen ops returns to Python and must take the GIL
    back; in the node the executor thread holds it while it takes in messages, so an encode that
    costs 3-4 ms alone took 9-12 ms there. The trace runs the whole graph in C++ without
    the GIL: `circlat bench speed`. The trace records operations, not shapes that the code reads as
    Python numbers, so it serves any batch size.

    Where the graph allows it the trace is of a channels-last copy of the model (oneDNN's
    convolutions run faster on NHWC tensors), frozen (``torch.jit.freeze``: each BatchNorm folded into
    the convolution before it): together 17 % less time an image on the development CPU at one
    thread (docs/experiments.md "Speed"); the caller's model is left as it was. Each variant is
    checked against the eager encoder on a batch of 3 before it is used, to float rounding (1e-4 of
    the latents' largest magnitude); the first that passes serves: channels-last and frozen, frozen,
    the plain trace (the second value names it). TorchScript is deprecated in recent torch; where a release
    drops it, this returns (None, "eager") and the encoder runs eagerly, as before."""
    cfg = model.cfg
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(3, cfg.channels, cfg.image_size, cfg.image_size, generator=gen).to(device)
    model = model.eval()
    with torch.no_grad():
        want = model.encode_latents(x)
    tol = 1e-4 * float(want.abs().max()) + 1e-6
    failure = "no variant matched the eager encoder"
    for channels_last, freeze in ((True, True), (False, True), (False, False)):
        try:
            with torch.no_grad(), warnings.catch_warnings():
                warnings.simplefilter("ignore", torch.jit.TracerWarning)
                warnings.simplefilter("ignore", DeprecationWarning)  # recent torch points to torch.export
                net = model
                if channels_last:
                    net = copy.deepcopy(model).to(memory_format=torch.channels_last)  # type: ignore[call-overload]
                traced = torch.jit.trace(_Encode(net, channels_last), x[:2], check_trace=False).eval()
                if freeze:
                    traced = torch.jit.freeze(traced)
                if torch.allclose(traced(x), want, rtol=0.0, atol=tol):
                    return traced, ", ".join(["trace"] + ["channels-last"] * channels_last + ["frozen"] * freeze)
        except Exception as e:  # noqa: BLE001 - any tracing failure: the next variant, at last eager
            failure = f"{type(e).__name__}: {e}"
    msg = f"TorchScript trace of the encoder failed ({failure}); running it eagerly."
    warnings.warn(msg, stacklevel=2)
    return None, "eager"


def export_onnx(model: ForwardNetwork) -> bytes:
    """The encoder (normalisation included) as an ONNX graph in memory, any batch size (opset 20).
    Needs the ``onnx`` package (torch's exporter).

    The model is captured by a closure, not registered as a submodule of the exported module: as a
    submodule its non-persistent buffers (the polar grid) did not reach the ONNX graph. A copy is
    exported, without gradients (the caller's model stays as it is)."""
    import copy
    import io

    model = copy.deepcopy(model).eval()
    for prm in model.parameters():
        prm.requires_grad_(False)

    class Encode(torch.nn.Module):
        def forward(self, x01: torch.Tensor) -> torch.Tensor:
            return model.encode_latents(x01)

    cfg = model.cfg
    x = torch.rand(2, cfg.channels, cfg.image_size, cfg.image_size, generator=torch.Generator().manual_seed(0))
    buf = io.BytesIO()
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            Encode(), (x,), buf, input_names=["x"], output_names=["z"],  # type: ignore[arg-type]
            dynamic_axes={"x": {0: "b"}, "z": {0: "b"}}, opset_version=20, dynamo=False,
        )  # fmt: skip
    return buf.getvalue()


def onnx_encoder(
    model: ForwardNetwork, device: str = "cpu", threads: int = 0
) -> Callable[[torch.Tensor], torch.Tensor]:
    """The encoder run by ONNX Runtime on the CPU (:func:`export_onnx`): the same latents as torch
    (checked on a batch of 3 before it is used) in less time on a CPU (`scripts/onnx_speed_probe.py`,
    docs/experiments.md "Speed"). ``threads`` (0 = torch's thread count) intra-op threads, which do not
    spin between calls (a spinning pool takes the cores the executor and the camera driver need)."""
    try:
        import onnx  # noqa: F401 - torch's exporter needs it
        import onnxruntime as ort
    except ImportError as e:
        raise CirclatError(
            "runtime=onnx needs ONNX Runtime: pip install onnxruntime onnx; or use runtime=torch."
        ) from e
    if device != "cpu":
        raise CirclatError(f"runtime=onnx runs on the CPU, device={device}: use device=cpu or runtime=torch.")
    try:
        graph = export_onnx(model)
    except Exception as e:  # noqa: BLE001 - any exporter failure is the same start-up error
        why = f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"
        raise CirclatError(f"runtime=onnx: the encoder could not be exported ({why}); use runtime=torch.") from e
    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = threads or torch.get_num_threads(), 1
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    sess = ort.InferenceSession(graph, so, providers=["CPUExecutionProvider"])

    def run(x01: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(sess.run(None, {"x": x01.contiguous().numpy()})[0])

    cfg = model.cfg
    x = torch.rand(3, cfg.channels, cfg.image_size, cfg.image_size, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        ref = model.eval().encode_latents(x)
    if not torch.allclose(run(x), ref, rtol=1e-4, atol=1e-4):
        raise CirclatError(
            "runtime=onnx: ONNX Runtime's latents differ from torch's for this model; use runtime=torch."
        )
    return run
