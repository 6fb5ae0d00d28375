<?xml version="1.0"?>
<package format="2">
  <name>kejia_arm</name>
  <version>0.1.0</version>
  <description>The KeJia six-joint harmonic-drive arm, its gripper and scene assets.</description>
  <maintainer email="kejia-arm@example.invalid">kejia-arm</maintainer>
  <license>BSD-3-Clause</license>
</package>
