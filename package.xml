<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>suspension_analysis</name>
  <version>0.1.0</version>
  <description>
    Trackside suspension set-up analysis from a 6-axis IMU, a GPS receiver and four suspension
    potentiometers: IMU/GPS fusion, six-DOF corner loads, Magic Formula 6.1 tyre slip inversion,
    transmissibility, live nodes and an offline bag-to-report tool.
  </description>
  <maintainer email="maintainers@suspension-analysis.invalid">suspension_analysis maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>suspension_analysis_msgs</depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-plotly</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- filterpy, pymap3d, rosbags, mcap, dask have no rosdep keys: pip, see requirements.lock. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
