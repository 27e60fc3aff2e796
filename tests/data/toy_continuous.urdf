<?xml version="1.0"?>
<robot name="toy">
  <link name="base"><visual><geometry><box size="0.2 0.2 0.2"/></geometry></visual></link>
  <link name="wheel">
    <visual><geometry><cylinder radius="0.1" length="0.05"/></geometry></visual>
  </link>
  <link name="slider"><visual><geometry><box size="0.05 0.05 0.3"/></geometry></visual></link>
  <link name="twin"><visual><geometry><sphere radius="0.05"/></geometry></visual></link>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="wheel"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="slider"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.2" effort="1" velocity="1"/>
  </joint>
  <joint name="slide_twin" type="prismatic">
    <parent link="base"/><child link="twin"/><origin xyz="-0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.2" effort="1" velocity="1"/>
    <mimic joint="slide" multiplier="1.0" offset="0.0"/>
  </joint>
</robot>
