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

"""What the node publishes (see README "Topics"), each from one estimate.

:class:`Outputs` creates the publishers on a node (relative names, so namespaces and remaps apply)
and turns one estimate into messages: the confidence first (also for estimates under the
threshold), then the rotation and grasp quaternions, the RViz pose and arrow, the debug image and
the plain angles; each only while someone subscribes to it (the debug image is not even built).
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped, QuaternionStamped, Vector3Stamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float64, String
from visualization_msgs.msg import Marker

from ..angles import axis_quaternion


class Outputs:
    TOPICS = (  # attribute, type, topic
        ("rotation", QuaternionStamped, "rotation"),
        ("grasp_q", QuaternionStamped, "grasp"),
        ("yaw", Float64, "yaw"),
        ("grasp", Float64, "grasp_angle"),
        ("confidence", Vector3Stamped, "confidence"),
        ("ambiguous", Bool, "ambiguous"),
        ("pose", PoseStamped, "pose"),  # RViz: Pose display
        ("marker", Marker, "marker"),  # RViz: Marker display
        ("debug", Image, "~/debug_image"),  # built only when subscribed
        ("object", String, "object"),  # library mode without object_id: the recognised object
    )

    def __init__(self, node):
        self.node = node
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = {attr: node.create_publisher(t, topic, qos) for attr, t, topic in self.TOPICS}

    def confidence(self, header, confidence: float, peak: float, ambiguous: bool) -> None:
        """``confidence`` x: the posterior mass near the estimate, y: the peak cosine, z: 1 if ambiguous."""
        if self._wanted("confidence"):
            msg = Vector3Stamped()
            msg.header = header
            msg.vector.x, msg.vector.y, msg.vector.z = confidence, peak, 1.0 if ambiguous else 0.0
            self.pubs["confidence"].publish(msg)
        if self._wanted("ambiguous"):
            self.pubs["ambiguous"].publish(Bool(data=ambiguous))

    def orientation(self, header, axis: str, yaw: float, grasp: float, position=None) -> None:
        """The rotation and grasp quaternions about ``axis``, and the RViz pose and arrow (at ``position``,
        (x, y, z) metres in the image's frame, where the node knows it: crop depth with camera_info)."""
        for attr, ang in (("rotation", yaw), ("grasp_q", grasp)):
            if self._wanted(attr):
                q = QuaternionStamped()
                q.header = header
                q.quaternion.x, q.quaternion.y, q.quaternion.z, q.quaternion.w = axis_quaternion(axis, ang)
                self.pubs[attr].publish(q)
        self.rviz(header, axis, yaw, position)

    def rviz(self, header, axis: str, yaw: float, position=None) -> None:
        """PoseStamped (orientation = the estimate; position the object's place, or zero where the node
        does not know it: without depth and camera_info its distance is unknown) and an arrow Marker
        along the turned +x axis, both in the image's frame."""
        want_pose, want_marker = self._wanted("pose"), self._wanted("marker")
        if not (want_pose or want_marker):
            return
        x, y, z, w = axis_quaternion(axis, yaw)
        pose = PoseStamped()
        pose.header = header
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = x, y, z, w
        if position is not None:
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
        if want_pose:
            self.pubs["pose"].publish(pose)
        if want_marker:
            m = Marker(ns="circlat", id=0, type=Marker.ARROW, action=Marker.ADD)
            m.header = header
            m.pose = pose.pose
            m.scale.x, m.scale.y, m.scale.z = 0.1, 0.01, 0.01  # a 10 cm arrow
            m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.2, 0.2, 1.0
            self.pubs["marker"].publish(m)

    def _wanted(self, attr: str) -> bool:
        """Whether anyone listens on this output: a message nobody subscribes to is neither built nor
        published: nothing would be delivered, and serialising and building them costs time on every pair."""
        return self.pubs[attr].get_subscription_count() > 0

    def _pub(self, attr: str, msg) -> None:
        """Publish ``msg`` where someone listens (:meth:`_wanted`)."""
        if self._wanted(attr):
            self.pubs[attr].publish(msg)

    def wants_debug(self) -> bool:
        return self._wanted("debug")

    def debug(self, header, rgb) -> None:
        """An (h, w, 3) uint8 RGB panel as ``~/debug_image``."""
        from ..imgcodec import image_fields

        f = image_fields(rgb, "rgb8")
        msg = Image(
            height=f["height"], width=f["width"], encoding="rgb8", is_bigendian=0, step=f["step"], data=f["data"]
        )
        msg.header = header
        self.pubs["debug"].publish(msg)

    def angles(self, yaw: float, grasp: float) -> None:
        self._pub("yaw", Float64(data=yaw))
        self._pub("grasp", Float64(data=grasp))

    def object(self, header, name: str) -> None:
        """Library mode without ``object_id``: the object the view was recognised as."""
        self._pub("object", String(data=name))

    def destroy(self) -> None:
        for pub in self.pubs.values():
            self.node.destroy_publisher(pub)
        self.pubs = {}
