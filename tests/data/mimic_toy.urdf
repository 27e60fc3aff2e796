<?xml version="1.0"?>
<robot name="toy">
  <link name="base"><visual><geometry><box size="0.2 0.2 0.2"/></geometry></visual></link>
  <link name="zslider"><visual><geometry><box size="0.05 0.05 0.3"/></geometry></visual></link>
  <link name="atwin"><visual><geometry><sphere radius="0.05"/></geometry></visual></link>
  <joint name="zslide" type="prismatic">
    <parent link="base"/><child link="zslider"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.2" effort="1" velocity="1"/>
  </joint>
  <joint name="atwin_joint" type="prismatic">
    <parent link="base"/><child link="atwin"/><origin xyz="-0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.3" effort="1" velocity="1"/>
    <mimic joint="zslide" multiplier="-1.5" offset="0.01"/>
  </joint>
</robot>