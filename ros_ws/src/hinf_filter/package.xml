<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hinf_filter</name>
  <version>0.1.0</version>
  <description>H-infinity filter design for deck motion (Eq. 4-9) and the filter node.</description>
  <maintainer email="wavecomp@example.org">wavecomp team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>wavecomp_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>python3-control</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
