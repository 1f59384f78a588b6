<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.14</version>
  <description>
    Only tf2_msgs/TFMessage, for machines without a ROS 2 distribution (ROS 2 from PyPI,
    which has no tf2_msgs wheel).  Same definition as Jazzy's, so the same type hash:
    it interoperates with the real tf2_msgs.  Never built where the system has tf2_msgs.
  </description>
  <maintainer email="asoc_ros@example.com">asoc_ros developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
