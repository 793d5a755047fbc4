<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>iqv_metrics</name>
  <version>0.1.0</version>
  <description>MCAP recorder, offline engine and evaluator (metrics tables, plots), replay and experiment runner.</description>
  <maintainer email="maintainers@users.noreply.iqvmarine.example">IQV maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- sibling packages of this workspace -->
  <exec_depend>iqv_vessel_sim</exec_depend>
  <exec_depend>iqv_trajectory</exec_depend>
  <exec_depend>iqv_controller</exec_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <!-- MCAP I/O: the pip packages "mcap" and "mcap-ros2-support" (pinned in the
       workspace requirements.txt). They have no rosdep key, so the dependency is
       documented here rather than declared; install them with pip:
  <exec_depend>mcap</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
