<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rlgl_world</name>
  <version>0.1.0</version>
  <description>The game as a whole: scenario, dynamics, referee, world node, recorder, launcher, analysis and replay.</description>
  <maintainer email="maintainers@rlgl.example.org">rlgl maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rlgl_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rlgl_doll</exec_depend>
  <exec_depend>rlgl_player</exec_depend>
  <!-- Python packages: rosdep keys of rosdistro, or of ../../rosdep/rlgl.yaml (the *-pip ones) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
