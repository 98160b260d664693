<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hover_afsmc</name>
  <version>0.3.0</version>
  <description>
    The Quanser 3-DOF Hover real-time loop as rclpy nodes: a plant simulator with an
    actuator fault injector, an adaptive fuzzy sliding-mode controller (AFSMC), an LQR
    controller, a square-wave reference generator and an MCAP recorder.
  </description>
  <maintainer email="hover_afsmc@example.com">hover_afsmc developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 packages the nodes, the launch file and the bag tools import or read. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python libraries, by their rosdep keys.  mcap-ros2-support brings mcap and, with
       it, zstandard and lz4 (the chunk compressions), which have no rosdep key. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- The compiled kernels (optional: without numba the same code runs as Python). -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- The live view (live_view) needs foxglove-sdk, which has no rosdep key: on a ROS
       install, pip install foxglove-sdk==0.30.3 (make setup installs it). -->
  <!-- The campaign tool's engine, dask, distributed and pyarrow, has no rosdep key (not
       even a pip one): requirements/lock.txt pins it, and nothing but the campaign tool
       imports it (pip install dask distributed pyarrow on a ROS install). -->

  <!-- What the tests import or run: pytest, hypothesis, the lint tools, and the real
       clients (the ros2 command line, launch, and Node.js for Foxglove's decoders). -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>pydocstyle</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>ros2cli</test_depend>
  <test_depend>ros2run</test_depend>
  <test_depend>ros2launch</test_depend>
  <test_depend>ros2param</test_depend>
  <test_depend>ros2service</test_depend>
  <test_depend>ros2topic</test_depend>
  <test_depend>nodejs</test_depend>
  <test_depend>npm</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
