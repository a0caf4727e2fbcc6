<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>litevla_ros</name>
  <version>0.1.0</version>
  <description>LiteVLA ROS 2 nodes: camera to action chunks on /cmd_vel, teleop capture, sim bridge.</description>
  <maintainer email="dev@litevla.invalid">LiteVLA developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- The litevla Python package itself comes from pip: see the README, "Deploy on a TurtleBot 4". -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
