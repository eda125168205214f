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

"""Write docs/parameters.md from ros2_circlat.params (test_package holds it verbatim)."""

from pathlib import Path

from ros2_circlat.params import markdown_table

HEAD = """# Node parameters

`circlat_node --help` prints the same tables and exits without starting anything. Every parameter is in
`config/circlat_node.yaml` with its default (installed to `share/ros2_circlat/config`); this page, the
help text, the node's declarations and `circlat estimate --set` come from one table,
`ros2_circlat/params.py` (regenerate this page with `python3 scripts/params_doc.py`). Runtime
parameters change with `ros2 param set` and take effect at once; the others are read at configure:
`ros2 param set` takes them only while the node is unconfigured (with `autostart:=false`, or after
`deactivate` and `cleanup`), then `configure` reads them.

"""

DETAILS = """
## In more words

**`crop`** says where the object is. `auto` (the default) takes what arrives: `depth` while aligned
depth images arrive on every side that needs one, else `mask` while masks do, else `roi` while ROIs
do, else `none`; an input counts as arriving while it came within the last 3 images of its side. A
change of the crop in effect is logged once, restarts pairing (no pair is cut two ways) and shows in
`/diagnostics` (`crop_in_effect`, `crop_switches`). `none`: the model's mask head finds the object in
the whole frame.
`roi`: a `sensor_msgs/RegionOfInterest` on `<image topic>/roi` (the latest per side), cropped to a
square `crop_scale` times its longer side. `mask`: a mono8 Image on `<image topic>/mask`, paired by
stamp; it also erases the background. `depth`: an aligned depth Image (16UC1 mm or 32FC1 m) on
`<image topic>/depth`, paired by stamp; the object is the blob standing `depth_min_height` out of
its supporting plane (RANSAC on inverse depth) nearest the image centre, then cropped as a mask;
with `camera_info_topic` (default: beside `current_topic`) its intrinsics place the object (`pose`'s
position: the mean of its visible surface points, metres, in the image's optical frame). `grabcut`
needs no extra input: GrabCut on the colours in the latest `<image topic>/roi` (the piece nearest the
box's centre), or without one over the whole frame seeded by a mask head (`grabcut_seed`: a
checkpoint path or a shipped model's bare name; `model` = `model_path`'s own head; a model without a
head: the frame less 20 % on each edge); about 20 ms a view. A cropped view whose levels span less
than `min_level_range` is counted under `blank_views` and never estimated.

**`peer_check`** (crop mask, depth or grabcut): the published confidence is multiplied by exp(-d / 5
degrees), d the estimate's disagreement (modulo a half turn) with polar correlation on the same two
crops and on a second pair: the object's two height maps (depth) or its two silhouettes (mask,
grabcut); with grabcut also by (smaller mask / larger mask)^2. The published angle is the second
pair's (the object's shape) unless the model and the colour peer agree within 5 degrees against it
(then the model's: `peer_replaced`), turned by half a turn where two of the three see it so (with
grabcut: where the silhouettes do).

**`accuracy`** (object-centred models, pair and reference modes): `auto` runs the accurate path
(the mask head averaged over four quarter turns, eq. 7's six best peaks verified by registering the
views) on every pair whose cost fits 0.8 of the period between pairs, one pass otherwise (both costs
measured as it runs; `/diagnostics` counts each path); `fast`: one pass always; `accurate`: the
accurate path always (pairs that arrive faster wait or are dropped, as `max_pending` says). The
finer inference settings (`mask_rotations`, `placement_search`, `verify_candidates`, ...) belong to a
checkpoint: `circlat export --checkpoint IN --out OUT --set NAME=VALUE`, then `model_path:=OUT`.

**`second_opinion`** (pair and reference modes): a second checkpoint asked about the pairs the model
is unsure of (confidence under 0.5), whose answer is published where its confidence is higher by 0.1
(counted in `second_opinions`); `auto` = the table-top model (`circlat_tabletop.pt`) beside the
default model, none beside another; `''` = never; a path or a shipped model's bare name.

**`model_path`, `camera_elevation_deg`**: a checkpoint carries R, its input size and normalisation. With
`model_path` empty, `camera_elevation_deg` picks the shipped model for the nearest of 10, 30, 50, 70
(side and oblique views) and 89 degrees (overhead, the default); -1 = the default model.

**`confidence_threshold`** (default 0.97): the confidence is P(grasp within 10 degrees): the latent's
probability mass within 10 degrees of the estimate, calibrated per crop and path by the maps the
checkpoint carries (`circlat bench calibrate`, `circlat export --calibration`; a checkpoint without
them publishes the raw mass, and the node warns at start-up). A pair under the threshold keeps its
`confidence` message but gets no angle (counted as `low_confidence`; `/diagnostics` says how many);
`-1` publishes every angle.

**`axis_sign`, `axis`**: +1 is REP 103, a right-hand angle about +`axis` of the image's frame
(clockwise on the display for an optical frame, `axis:=z`); -1: counter-clockwise on the display.
`axis:=x` suits a `camera_link`-style frame.

**`mode`**: `pair` pairs both topics by stamp; `reference` estimates every current image against the
last reference image (or the one `~/capture_reference` takes); `library` against a stored object
(`library_path`: a scan library (its turntable scan) or a pose library (its default pose);
`object_id` empty with a scan library: the object is recognised and published on `object`).

**Queues.** `max_pending` 1 keeps only the newest complete pair (a live camera never gets a stale
answer); more lets a bag replay have every pair answered. `jump_tolerance`: a stamp this far before
the last pair (a looped bag, a restarted driver, a reset sim clock) resets pairing instead of being
dropped as late. `max_queue_mb` bounds the decoded images waiting for their partner.

**Expert.** `parallel_pair` encodes the two images of a pair on two threads at once, each with
`threads` torch threads (on 2 cores a pair then costs about one image's time). `spin_wait_ms`: after
each pair the inference thread polls for the next this long (yielding its core) before it blocks:
lower latency on machines whose idle cores come back slowly, at the price of a busy core.
`runtime:=onnx` runs the encoder under ONNX Runtime on the CPU (the same latents; `pip install
onnxruntime onnx`). `max_pixels`: a compressed image's declared size is checked before it is decoded.
`image_transport` is image_transport's own name (`transport` is not taken: the node names it at start-up).
"""

out = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"
text = HEAD + markdown_table() + DETAILS
old = out.read_text() if out.is_file() else ""
out.write_text(text)
print("docs/parameters.md:", "unchanged" if text == old else "rewritten")
