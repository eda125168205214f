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

"""Files shipped with the package (models, bags, configs), found in the source tree or an install.

No ROS import here: benchmarks and tools find the shipped model without loading rclpy.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DEFAULT_MODEL = "circlat_robust.pt"  # see models/circlat_robust.md; circlat_n5.pt is the earlier overhead model
GRABCUT_SEED_MODEL = "circlat_tabletop.pt"  # crop:=grabcut's seed without an ROI, the node's grabcut_seed
SECOND_OPINION_MODEL = "circlat_tabletop.pt"  # asked where the default model is unsure (second_opinion auto)
# (docs/experiments.md, "GrabCut seeded by the mask head": on tables the table-top head seeds better cuts)


def shipped_file(*parts: str) -> Path:
    """A file shipped with the package: the source tree's copy, else the installed share/ros2_circlat/
    one (pip or colcon install), else the ament index."""
    here = Path(__file__).resolve().parent
    cands = [here.parent.joinpath(*parts), Path(sys.prefix, "share", "ros2_circlat", *parts)]
    cands += [p.joinpath("share", "ros2_circlat", *parts) for p in here.parents]
    for cand in cands:
        if cand.exists():
            return cand
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("ros2_circlat"), *parts)
    except Exception:
        return cands[0]


# The shipped model for each camera elevation (degrees above the table; the APC layout's N1..N5,
# ``data.synth.ELEVATIONS_DEG``): the node's ``camera_elevation_deg`` picks the nearest. From 10 to 70
# degrees the turn is out of the image plane: a learned latent per camera (N1-N4, docs/experiments.md
# "Side-view models"); straight down, the default model.
CAMERA_MODELS: dict[float, str] = {
    10.0: "circlat_n1.pt",
    30.0: "circlat_n2.pt",
    50.0: "circlat_n3.pt",
    70.0: "circlat_n4.pt",
    89.0: DEFAULT_MODEL,
}


def default_model_path() -> str:
    """The shipped default model (see models/circlat_robust.md)."""
    return str(shipped_file("models", DEFAULT_MODEL))


def second_opinion_for(value: str, checkpoint) -> str:
    """The node's ``second_opinion`` resolved for model ``checkpoint``: ``auto`` is the table-top model
    beside the shipped default and nothing beside another model; other values as given ('' = none)."""
    if value != "auto":
        return value
    default = os.path.realpath(str(checkpoint)) == os.path.realpath(default_model_path())
    return SECOND_OPINION_MODEL if default else ""


def model_for_elevation(elevation_deg: float) -> tuple[float, str]:
    """(the elevation the model was trained for, its path): the shipped model whose camera elevation
    is nearest ``elevation_deg`` (0 = a camera level with the table, 90 = straight down)."""
    if not 0.0 <= elevation_deg <= 90.0:
        raise ValueError(f"camera elevation {elevation_deg} is outside [0, 90] degrees")
    best = min(CAMERA_MODELS, key=lambda e: (abs(e - elevation_deg), -e))
    return best, str(shipped_file("models", CAMERA_MODELS[best]))


# Fast DDS's environment variable for a profile file (2.x, Jazzy's; 3.x reads FASTDDS_DEFAULT_PROFILES_FILE)
DDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def dds_profile_path() -> str:
    """The shipped Fast DDS profile for camera-sized images (config/fastdds_large_images.xml: a
    shared-memory segment that holds whole frames)."""
    return str(shipped_file("config", "fastdds_large_images.xml"))


def dds_profile_in_effect() -> str:
    """The Fast DDS profile file this process's environment names, or "" (Fast DDS's defaults)."""
    import os

    return next((os.environ[v] for v in DDS_PROFILE_VARIABLES if os.environ.get(v)), "")


def node_command(model_path: str, *params: str, namespace: str = "/circlat") -> list[str]:
    """The command line that starts the node as its own process (as on a robot) with a reliable
    depth-10 QoS, for the demo and the benchmarks: ``params`` are extra ``name:=value`` settings."""
    import sys

    argv = [sys.executable, "-m", "ros2_circlat.cli", "node", "--ros-args", "-r", f"__ns:={namespace}"]
    for prm in (f"model_path:={model_path}", "reliable:=true", "qos_depth:=10", *params):
        argv += ["-p", prm]
    return argv
