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
  <!-- the node sets' launch files and iqv-experiment's shared description of them -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- MCAP I/O (the rosdep key installs the pip package, which brings "mcap") -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- iqv-offline's and the campaigns' batch kernel (numba compiles the shared equations) -->
  <exec_depend>python3-numba</exec_depend>
  <!-- progress of iqv-campaign and iqv-tune -->
  <exec_depend>python3-tqdm</exec_depend>

  <!-- pip-only, no rosdep key (pinned in the workspace requirements.txt; README, "On a stock
       ROS 2 install"): iqv-campaign needs dask, distributed and pyarrow, iqv-tune needs
       optuna and cmaes as well:
         pip install dask==2026.8.0 distributed==2026.8.0 pyarrow==26.0.1 optuna==5.1.0 cmaes==0.13.1
       Every other command and node runs without them. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
