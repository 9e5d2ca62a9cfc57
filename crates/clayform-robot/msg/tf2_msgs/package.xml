<?xml version="1.0"?>
<package format="2">
  <name>tf2_msgs</name>
  <version>0.0.0</version>
  <description>Message definitions copied from Debian's ros-tf2_msgs package (BSD).</description>
  <maintainer email="none@example.com">clayform</maintainer>
  <license>BSD</license>
</package>
