<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ros2_circlat</name>
  <version>0.1.0</version>
  <description>Object rotation (yaw) and grasp-angle estimation between two camera views with bio-inspired circular latent spaces (Plebe and Da Lio).</description>
  <maintainer email="maintainers@ros2-circlat.invalid">ros2_circlat maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- the installed launch file -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-skimage</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- also from pip, no rosdep key checked: mcap (the bag writer's MCAP files, see setup.py) -->
  <!-- optional, from pip: onnx and onnxruntime for the node's runtime:=onnx (setup.py extra "onnx") -->
  <!-- torch is deliberately not a rosdep key here: python3-pytorch-pip installs an unpinned torch, a CUDA
       build of several GB. Install the CPU wheel yourself (README "Install"): pip install torch==2.13.0 -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>ament_copyright</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>lifecycle_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
