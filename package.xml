<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>piezo_openloop</name>
  <version>0.1.0</version>
  <description>
    Sensorless precision positioning of piezoelectric actuators: Prandtl-Ishlinskii
    hysteresis inverse, creep compensation without inversion and ZV/ZVD input shaping,
    a plant simulator, rosbag2 recording and offline comparison/diagnosis tools.
  </description>
  <maintainer email="maintainers@piezo-openloop.invalid">piezo_openloop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
