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

"""Launch circlat_node, a lifecycle node, in a namespace with its parameters file.

    ros2 launch ros2_circlat circlat.launch.py
    ros2 launch ros2_circlat circlat.launch.py namespace:=left_arm model_path:=/models/mine.pt \
        current_topic:=/camera/color/image_raw use_sim_time:=true

Every topic of the node is relative, so ``namespace`` moves all of them (inputs
``<ns>/reference/image_raw`` and ``<ns>/current/image_raw``; outputs ``<ns>/rotation``, ...). The
parameters file (default: the installed ``config/circlat_node.yaml``, keyed ``/**``) applies
whatever ``node_name`` is; a node-parameter argument below overrides it only where it is given on
the command line (left out, the file's value stands). ``autostart:=false`` leaves the node
unconfigured for a lifecycle manager (``ros2 lifecycle set <ns>/<node_name> configure``); start-up
parameters can then still be set (``ros2 param set``) before ``configure`` reads them.
``dds_profile`` (default: the installed ``config/fastdds_large_images.xml``, unless the environment
already names one) is the Fast DDS profile every process this launch starts uses: whole camera
frames through shared memory (README "Speed"); launch the camera driver here, or export it for it.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import LifecycleNode

from launch import LaunchDescription

UNSET = "<params_file>"  # a node-parameter argument left out: the parameters file's value stands
# launch argument -> (default, description); those in NODE_PARAMETERS set the node parameter of the same name
ARGUMENTS = {
    "namespace": ("circlat", "namespace of the node and of all its topics"),
    "node_name": ("circlat_node", "node name"),
    "params_file": (None, "parameters YAML (default: share/ros2_circlat/config/circlat_node.yaml)"),
    "use_sim_time": (UNSET, "use /clock (e.g. with `ros2 bag play --clock`); default: the parameters file's"),
    "model_path": (UNSET, "checkpoint .pt ('' = the shipped default model); default: the parameters file's"),
    "camera_elevation_deg": (UNSET, "camera elevation above the table (0-90): the shipped model for it"),
    "reference_topic": (UNSET, "reference image topic; default: the parameters file's"),
    "current_topic": (UNSET, "current image topic; default: the parameters file's"),
    "image_transport": (UNSET, "raw or compressed (<topic>/compressed); default: the parameters file's"),
    "autostart": (UNSET, "false: wait for a lifecycle manager; default: the parameters file's"),
    "dds_profile": (None, "Fast DDS profile for what this launch starts (default: config/fastdds_large_images.xml)"),
}
NODE_PARAMETERS = (
    "use_sim_time",
    "model_path",
    "camera_elevation_deg",
    "reference_topic",
    "current_topic",
    "image_transport",
    "autostart",
)
DDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
VALUE_TYPES = {"use_sim_time": bool, "camera_elevation_deg": float, "autostart": bool}  # the others: strings


def given_overrides(values: dict) -> dict:
    """The node parameters the command line gave ({name: launch argument text}, UNSET where left out),
    typed as the node declares them; what is left out is not overridden (the parameters file's stands)."""
    out = {}
    for name in NODE_PARAMETERS:
        text = values.get(name, UNSET)
        if text == UNSET:
            continue
        kind = VALUE_TYPES.get(name, str)
        out[name] = text.strip().lower() in ("true", "1") if kind is bool else kind(text)
    return out


def generate_launch_description():
    share = get_package_share_directory("ros2_circlat")
    shipped = {  # the arguments whose default is an installed file
        "params_file": os.path.join(share, "config", "circlat_node.yaml"),
        # a profile the environment already names wins over the shipped one
        "dds_profile": EnvironmentVariable(
            "FASTRTPS_DEFAULT_PROFILES_FILE", default_value=os.path.join(share, "config", "fastdds_large_images.xml")
        ),
    }
    args = [
        DeclareLaunchArgument(name, default_value=shipped[name] if default is None else default, description=text)
        for name, (default, text) in ARGUMENTS.items()
    ]
    # Fast DDS 2.x (Jazzy) and 3.x read these; the publisher's (camera driver's) setting is the one that counts
    dds = [SetEnvironmentVariable(v, LaunchConfiguration("dds_profile")) for v in DDS_PROFILE_VARIABLES]

    def node(context):
        values = {name: LaunchConfiguration(name).perform(context) for name in NODE_PARAMETERS}
        return [
            LifecycleNode(
                package="ros2_circlat",
                executable="circlat_node",
                name=LaunchConfiguration("node_name"),
                namespace=LaunchConfiguration("namespace"),
                parameters=[LaunchConfiguration("params_file").perform(context), given_overrides(values)],
                output="screen",
                emulate_tty=True,
            )
        ]

    return LaunchDescription(args + dds + [OpaqueFunction(function=node)])
