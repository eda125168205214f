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

"""Default topic names, message types and the QoS a camera driver offers (REP 2003)."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from ..errors import CirclatError

if TYPE_CHECKING:
    from rosbags.interfaces import Qos

REFERENCE = "/circlat/reference/image_raw"
CURRENT = "/circlat/current/image_raw"
TRUTH = "/circlat/truth/relative_yaw"
IMAGE_TYPE = "sensor_msgs/msg/Image"
TRUTH_TYPE = "geometry_msgs/msg/QuaternionStamped"
PAIRS_KEY = "circlat.pairs"  # custom_data: JSON list of per-pair records (object, camera, poses, yaw)
INFO_KEY = "circlat.info"  # custom_data: JSON dict (dataset, camera, topics, seed)


_TOPIC = re.compile(r"^(~/?|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def check_topic_name(name: str, what: str = "topic") -> str:
    """``name`` if ROS 2 accepts it as a topic name (letters, digits and underscores in ``/``-separated
    tokens that do not start with a digit, an optional leading ``/`` or ``~``), else a CirclatError
    in one line: a bag written or remapped with it could never be played."""
    if not isinstance(name, str) or not _TOPIC.match(name):
        raise CirclatError(
            f"{what} {name!r} is not a valid ROS 2 topic name (letters, digits, _ in /-separated tokens that "
            f"do not start with a digit), e.g. /circlat/current/image_raw."
        )
    return name


def camera_qos() -> Qos:
    """Reliable, volatile, keep-last 10: what camera drivers offer."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(sec=0, nsec=0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=10,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )
