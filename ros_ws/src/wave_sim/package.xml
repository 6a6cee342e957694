<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wave_sim</name>
  <version>0.1.0</version>
  <description>PyBullet co-simulation of the sea, ship, 3-DOF wave platform and 6-DOF Stewart platform, with sensor and actuator models.</description>
  <maintainer email="wavecomp@example.org">wavecomp team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>wavecomp_common</exec_depend>
  <exec_depend>stewart_controller</exec_depend>
  <exec_depend>wave_predictor</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
