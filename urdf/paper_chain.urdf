<?xml version="1.0"?>
<!-- The body of the paper's experiments (Sundaresan et al., section 5):
     a free base and three parts in one chain, joints of 3, 2 and 2 DoF (K = 7). -->
<robot name="paper_chain">
  <link name="base">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.15 0.12 0.3"/></geometry>
    </visual>
  </link>
  <joint name="j1_x" type="revolute">
    <parent link="base"/>
    <child link="part1_j1_x_link"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>
  </joint>
  <link name="part1_j1_x_link">
  </link>
  <joint name="j1_y" type="revolute">
    <parent link="part1_j1_x_link"/>
    <child link="part1_j1_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>
  </joint>
  <link name="part1_j1_y_link">
  </link>
  <joint name="j1_z" type="revolute">
    <parent link="part1_j1_y_link"/>
    <child link="part1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>
  </joint>
  <link name="part1">
    <visual>
      <origin xyz="0 0 0.18" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.06 0.06 0.18"/></geometry>
    </visual>
  </link>
  <joint name="j2_x" type="revolute">
    <parent link="part1"/>
    <child link="part2_j2_x_link"/>
    <origin xyz="0 0 0.36" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/>
  </joint>
  <link name="part2_j2_x_link">
  </link>
  <joint name="j2_y" type="revolute">
    <parent link="part2_j2_x_link"/>
    <child link="part2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/>
  </joint>
  <link name="part2">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.05 0.05 0.15"/></geometry>
    </visual>
  </link>
  <joint name="j3_x" type="revolute">
    <parent link="part2"/>
    <child link="part3_j3_x_link"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/>
  </joint>
  <link name="part3_j3_x_link">
  </link>
  <joint name="j3_y" type="revolute">
    <parent link="part3_j3_x_link"/>
    <child link="part3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/>
  </joint>
  <link name="part3">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.04 0.06 0.1"/></geometry>
    </visual>
  </link>
</robot>
