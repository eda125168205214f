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

"""``circlat export``: a training checkpoint -> a small shippable one.

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations

from ..errors import CirclatError


def _export(a):
    from ..checkpoint import export_checkpoint

    settings = {}
    for kv in a.set or []:
        k, sep, v = kv.partition("=")
        if not sep:
            raise CirclatError(f"--set {kv!r}: write KEY=VALUE, e.g. mask_rotations=4.")
        settings[k] = v
    calibration = None
    if a.calibration:
        import json

        try:
            with open(a.calibration) as f:
                calibration = json.load(f)
        except (OSError, ValueError) as e:
            raise CirclatError(f"--calibration {a.calibration}: {e}") from None
    size, step = export_checkpoint(
        a.checkpoint, a.out, settings, half=a.half, encoder_only=a.encoder_only, calibration=calibration
    )
    print(f"wrote {a.out} ({size / 1e6:.2f} MB, step {step}, no optimizer state)")


def register(sub) -> None:
    e = sub.add_parser("export", help="a training checkpoint -> a small shippable one (no optimizer state)")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--out", required=True)
    e.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="inference setting, e.g. mask_rotations=4, verify_candidates=6 or verify_window=false "
        "(an unknown key lists them)",
    )
    e.add_argument("--half", action="store_true", help="store float16 weights")
    e.add_argument(
        "--calibration", metavar="JSON", help="circlat bench calibrate's calibration.json: the published confidence"
    )
    e.add_argument(
        "--encoder-only",
        action="store_true",
        help="leave the decoder out: what the node and eq. 7 need (circlat evaluate then skips the forward metrics)",
    )
    e.set_defaults(func=_export)
