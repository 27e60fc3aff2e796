<?xml version="1.0"?>
<!-- A human body of simple shapes (ellipsoids) for kctrack, about 1.75 m tall.
     Joint names follow the OpenSim (gait2392 / Rajagopal) convention, angles in radians.
     Frame: x forward, y left, z up; the pelvis is the root link.
     Limits: anatomical ranges; hip_adduction -50..30 deg as OpenSim's gait2392 (Pose2Sim's
     model: -60..30) and arm_rot +-90 deg as Pose2Sim's model (a man balancing on one leg
     abducts his hip past the earlier -28.6 deg and turns his arm past 68.8 deg).
     Zero pose: Pose2Sim's OpenSim model's (Model_Pose2Sim_simple.osim), so that a coordinate
     of angles.mot means what OpenSim's of that name does: with every coordinate 0 the trunk,
     head, thighs, shanks and upper arms point where that model's markers do (rotations of
     4.6 deg at the lumbar joint, 16.1 at the neck, 3.7 at each hip, 5.6 at each knee, 8.4
     at each shoulder; the feet and hands are as before). Each rotation
     R0 sits in the origin of its chain's last joint, whose axis is re-expressed (R0^T a) so
     that every axis stays where it was in its parent (benchmarks/opensim_neutral.py). -->
<robot name="kctrack_human">
  <link name="pelvis">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.12 0.16 0.1"/></geometry>
    </visual>
  </link>
  <joint name="hip_flexion_r" type="revolute">
    <parent link="pelvis"/>
    <child link="femur_r_hip_flexion_r_link"/>
    <origin xyz="0 -0.09 -0.07" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2" effort="100" velocity="10"/>
  </joint>
  <link name="femur_r_hip_flexion_r_link">
  </link>
  <joint name="hip_adduction_r" type="revolute">
    <parent link="femur_r_hip_flexion_r_link"/>
    <child link="femur_r_hip_adduction_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.87" upper="0.52" effort="100" velocity="10"/>
  </joint>
  <link name="femur_r_hip_adduction_r_link">
  </link>
  <joint name="hip_rotation_r" type="revolute">
    <parent link="femur_r_hip_adduction_r_link"/>
    <child link="femur_r"/>
    <origin xyz="0 0 0" rpy="0.0554551 0.0317001 0.000879266"/>
    <axis xyz="-0.0316948 0.0553989 0.997961"/>
    <limit lower="-0.7" upper="0.7" effort="100" velocity="10"/>
  </joint>
  <link name="femur_r">
    <visual>
      <origin xyz="0 0 -0.21" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.075 0.075 0.23"/></geometry>
    </visual>
  </link>
  <joint name="knee_angle_r" type="revolute">
    <parent link="femur_r"/>
    <child link="tibia_r"/>
    <origin xyz="0 0 -0.42" rpy="-0.0873624 -0.0441092 0.00192829"/>
    <axis xyz="0.00192641 0.996192 0.0871664"/>
    <limit lower="0" upper="2.1" effort="100" velocity="10"/>
  </joint>
  <link name="tibia_r">
    <visual>
      <origin xyz="0 0 -0.21" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.055 0.055 0.22"/></geometry>
    </visual>
  </link>
  <joint name="ankle_angle_r" type="revolute">
    <parent link="tibia_r"/>
    <child link="calcn_r_ankle_angle_r_link"/>
    <origin xyz="0 0 -0.42" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <link name="calcn_r_ankle_angle_r_link">
  </link>
  <joint name="subtalar_angle_r" type="revolute">
    <parent link="calcn_r_ankle_angle_r_link"/>
    <child link="calcn_r"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="100" velocity="10"/>
  </joint>
  <link name="calcn_r">
    <visual>
      <origin xyz="0.06 0 -0.05" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.12 0.05 0.035"/></geometry>
    </visual>
  </link>
  <joint name="hip_flexion_l" type="revolute">
    <parent link="pelvis"/>
    <child link="femur_l_hip_flexion_l_link"/>
    <origin xyz="0 0.09 -0.07" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2" effort="100" velocity="10"/>
  </joint>
  <link name="femur_l_hip_flexion_l_link">
  </link>
  <joint name="hip_adduction_l" type="revolute">
    <parent link="femur_l_hip_flexion_l_link"/>
    <child link="femur_l_hip_adduction_l_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.87" upper="0.52" effort="100" velocity="10"/>
  </joint>
  <link name="femur_l_hip_adduction_l_link">
  </link>
  <joint name="hip_rotation_l" type="revolute">
    <parent link="femur_l_hip_adduction_l_link"/>
    <child link="femur_l"/>
    <origin xyz="0 0 0" rpy="-0.0554551 0.0317001 -0.000879266"/>
    <axis xyz="0.0316948 0.0553989 -0.997961"/>
    <limit lower="-0.7" upper="0.7" effort="100" velocity="10"/>
  </joint>
  <link name="femur_l">
    <visual>
      <origin xyz="0 0 -0.21" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.075 0.075 0.23"/></geometry>
    </visual>
  </link>
  <joint name="knee_angle_l" type="revolute">
    <parent link="femur_l"/>
    <child link="tibia_l"/>
    <origin xyz="0 0 -0.42" rpy="0.0873624 -0.0441092 -0.00192829"/>
    <axis xyz="-0.00192641 0.996192 -0.0871664"/>
    <limit lower="0" upper="2.1" effort="100" velocity="10"/>
  </joint>
  <link name="tibia_l">
    <visual>
      <origin xyz="0 0 -0.21" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.055 0.055 0.22"/></geometry>
    </visual>
  </link>
  <joint name="ankle_angle_l" type="revolute">
    <parent link="tibia_l"/>
    <child link="calcn_l_ankle_angle_l_link"/>
    <origin xyz="0 0 -0.42" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <link name="calcn_l_ankle_angle_l_link">
  </link>
  <joint name="subtalar_angle_l" type="revolute">
    <parent link="calcn_l_ankle_angle_l_link"/>
    <child link="calcn_l"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="100" velocity="10"/>
  </joint>
  <link name="calcn_l">
    <visual>
      <origin xyz="0.06 0 -0.05" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.12 0.05 0.035"/></geometry>
    </visual>
  </link>
  <joint name="lumbar_extension" type="revolute">
    <parent link="pelvis"/>
    <child link="torso_lumbar_extension_link"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <link name="torso_lumbar_extension_link">
  </link>
  <joint name="lumbar_bending" type="revolute">
    <parent link="torso_lumbar_extension_link"/>
    <child link="torso_lumbar_bending_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <link name="torso_lumbar_bending_link">
  </link>
  <joint name="lumbar_rotation" type="revolute">
    <parent link="torso_lumbar_bending_link"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 -0.0796865 0"/>
    <axis xyz="0.0796022 0 0.996827"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="torso">
    <visual>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.12 0.17 0.25"/></geometry>
    </visual>
  </link>
  <joint name="neck_flexion" type="revolute">
    <parent link="torso"/>
    <child link="head_neck_flexion_link"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="head_neck_flexion_link">
  </link>
  <joint name="neck_bending" type="revolute">
    <parent link="head_neck_flexion_link"/>
    <child link="head_neck_bending_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="head_neck_bending_link">
  </link>
  <joint name="neck_rotation" type="revolute">
    <parent link="head_neck_bending_link"/>
    <child link="head"/>
    <origin xyz="0 0 0" rpy="0 0.281611 0"/>
    <axis xyz="-0.277903 0 0.960609"/>
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10"/>
  </joint>
  <link name="head">
    <visual>
      <origin xyz="0.02 0 0.13" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.1 0.08 0.12"/></geometry>
    </visual>
  </link>
  <joint name="arm_flex_r" type="revolute">
    <parent link="torso"/>
    <child link="humerus_r_arm_flex_r_link"/>
    <origin xyz="0 -0.2 0.43" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="2.6" effort="100" velocity="10"/>
  </joint>
  <link name="humerus_r_arm_flex_r_link">
  </link>
  <joint name="arm_add_r" type="revolute">
    <parent link="humerus_r_arm_flex_r_link"/>
    <child link="humerus_r_arm_add_r_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="0.3" effort="100" velocity="10"/>
  </joint>
  <link name="humerus_r_arm_add_r_link">
  </link>
  <joint name="arm_rot_r" type="revolute">
    <parent link="humerus_r_arm_add_r_link"/>
    <child link="humerus_r"/>
    <origin xyz="0 0 0" rpy="0.135429 -0.0584532 -0.00396532"/>
    <axis xyz="0.0584199 0.134785 0.989151"/>
    <limit lower="-1.57" upper="1.57" effort="100" velocity="10"/>
  </joint>
  <link name="humerus_r">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.045 0.045 0.16"/></geometry>
    </visual>
  </link>
  <joint name="elbow_flex_r" type="revolute">
    <parent link="humerus_r"/>
    <child link="ulna_r_elbow_flex_r_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.5" effort="100" velocity="10"/>
  </joint>
  <link name="ulna_r_elbow_flex_r_link">
  </link>
  <joint name="pro_sup_r" type="revolute">
    <parent link="ulna_r_elbow_flex_r_link"/>
    <child link="ulna_r"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>
  </joint>
  <link name="ulna_r">
    <visual>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.038 0.038 0.14"/></geometry>
    </visual>
  </link>
  <joint name="wrist_flex_r" type="revolute">
    <parent link="ulna_r"/>
    <child link="hand_r_wrist_flex_r_link"/>
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10"/>
  </joint>
  <link name="hand_r_wrist_flex_r_link">
  </link>
  <joint name="wrist_dev_r" type="revolute">
    <parent link="hand_r_wrist_flex_r_link"/>
    <child link="hand_r"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="hand_r">
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.025 0.045 0.08"/></geometry>
    </visual>
  </link>
  <joint name="arm_flex_l" type="revolute">
    <parent link="torso"/>
    <child link="humerus_l_arm_flex_l_link"/>
    <origin xyz="0 0.2 0.43" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="2.6" effort="100" velocity="10"/>
  </joint>
  <link name="humerus_l_arm_flex_l_link">
  </link>
  <joint name="arm_add_l" type="revolute">
    <parent link="humerus_l_arm_flex_l_link"/>
    <child link="humerus_l_arm_add_l_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2" upper="0.3" effort="100" velocity="10"/>
  </joint>
  <link name="humerus_l_arm_add_l_link">
  </link>
  <joint name="arm_rot_l" type="revolute">
    <parent link="humerus_l_arm_add_l_link"/>
    <child link="humerus_l"/>
    <origin xyz="0 0 0" rpy="-0.135429 -0.0584532 0.00396532"/>
    <axis xyz="-0.0584199 0.134785 -0.989151"/>
    <limit lower="-1.57" upper="1.57" effort="100" velocity="10"/>
  </joint>
  <link name="humerus_l">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.045 0.045 0.16"/></geometry>
    </visual>
  </link>
  <joint name="elbow_flex_l" type="revolute">
    <parent link="humerus_l"/>
    <child link="ulna_l_elbow_flex_l_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.5" effort="100" velocity="10"/>
  </joint>
  <link name="ulna_l_elbow_flex_l_link">
  </link>
  <joint name="pro_sup_l" type="revolute">
    <parent link="ulna_l_elbow_flex_l_link"/>
    <child link="ulna_l"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>
  </joint>
  <link name="ulna_l">
    <visual>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.038 0.038 0.14"/></geometry>
    </visual>
  </link>
  <joint name="wrist_flex_l" type="revolute">
    <parent link="ulna_l"/>
    <child link="hand_l_wrist_flex_l_link"/>
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10"/>
  </joint>
  <link name="hand_l_wrist_flex_l_link">
  </link>
  <joint name="wrist_dev_l" type="revolute">
    <parent link="hand_l_wrist_flex_l_link"/>
    <child link="hand_l"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.4" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <link name="hand_l">
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/unit_sphere.stl" scale="0.025 0.045 0.08"/></geometry>
    </visual>
  </link>
</robot>
