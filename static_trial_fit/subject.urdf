<?xml version='1.0' encoding='utf-8'?>
<robot name="kctrack_human">
  <!-- scaled by kctrack scale from human.urdf: lengths and meshes --><link name="pelvis">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.12343211 0.164576147 0.102860092" /></geometry>
    </visual>
  </link>
  <joint name="hip_flexion_r" type="revolute">
    <parent link="pelvis" />
    <child link="femur_r_hip_flexion_r_link" />
    <origin xyz="0 -0.0995569914 -0.0774332156" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-0.5" upper="2" effort="100" velocity="10" />
  </joint>
  <link name="femur_r_hip_flexion_r_link">
  </link>
  <joint name="hip_adduction_r" type="revolute">
    <parent link="femur_r_hip_flexion_r_link" />
    <child link="femur_r_hip_adduction_r_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-0.5" upper="0.35" effort="100" velocity="10" />
  </joint>
  <link name="femur_r_hip_adduction_r_link">
  </link>
  <joint name="hip_rotation_r" type="revolute">
    <parent link="femur_r_hip_adduction_r_link" />
    <child link="femur_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-0.7" upper="0.7" effort="100" velocity="10" />
  </joint>
  <link name="femur_r">
    <visual>
      <origin xyz="0 0 -0.180553048" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0644832316 0.0644832316 0.197748577" /></geometry>
    </visual>
  </link>
  <joint name="knee_angle_r" type="revolute">
    <parent link="femur_r" />
    <child link="tibia_r" />
    <origin xyz="0 0 -0.361106097" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="0" upper="2.1" effort="100" velocity="10" />
  </joint>
  <link name="tibia_r">
    <visual>
      <origin xyz="0 0 -0.199190566" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0521689578 0.0521689578 0.208675831" /></geometry>
    </visual>
  </link>
  <joint name="ankle_angle_r" type="revolute">
    <parent link="tibia_r" />
    <child link="calcn_r_ankle_angle_r_link" />
    <origin xyz="0 0 -0.398381132" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-0.7" upper="0.5" effort="100" velocity="10" />
  </joint>
  <link name="calcn_r_ankle_angle_r_link">
  </link>
  <joint name="subtalar_angle_r" type="revolute">
    <parent link="calcn_r_ankle_angle_r_link" />
    <child link="calcn_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-0.35" upper="0.35" effort="100" velocity="10" />
  </joint>
  <link name="calcn_r">
    <visual>
      <origin xyz="0.0569115903 0 -0.0474263253" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.113823181 0.0474263253 0.0331984277" /></geometry>
    </visual>
  </link>
  <joint name="hip_flexion_l" type="revolute">
    <parent link="pelvis" />
    <child link="femur_l_hip_flexion_l_link" />
    <origin xyz="0 0.0995569914 -0.0774332156" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-0.5" upper="2" effort="100" velocity="10" />
  </joint>
  <link name="femur_l_hip_flexion_l_link">
  </link>
  <joint name="hip_adduction_l" type="revolute">
    <parent link="femur_l_hip_flexion_l_link" />
    <child link="femur_l_hip_adduction_l_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="-1 0 0" />
    <limit lower="-0.5" upper="0.35" effort="100" velocity="10" />
  </joint>
  <link name="femur_l_hip_adduction_l_link">
  </link>
  <joint name="hip_rotation_l" type="revolute">
    <parent link="femur_l_hip_adduction_l_link" />
    <child link="femur_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 -1" />
    <limit lower="-0.7" upper="0.7" effort="100" velocity="10" />
  </joint>
  <link name="femur_l">
    <visual>
      <origin xyz="0 0 -0.180553048" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0644832316 0.0644832316 0.197748577" /></geometry>
    </visual>
  </link>
  <joint name="knee_angle_l" type="revolute">
    <parent link="femur_l" />
    <child link="tibia_l" />
    <origin xyz="0 0 -0.361106097" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="0" upper="2.1" effort="100" velocity="10" />
  </joint>
  <link name="tibia_l">
    <visual>
      <origin xyz="0 0 -0.199190566" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0521689578 0.0521689578 0.208675831" /></geometry>
    </visual>
  </link>
  <joint name="ankle_angle_l" type="revolute">
    <parent link="tibia_l" />
    <child link="calcn_l_ankle_angle_l_link" />
    <origin xyz="0 0 -0.398381132" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-0.7" upper="0.5" effort="100" velocity="10" />
  </joint>
  <link name="calcn_l_ankle_angle_l_link">
  </link>
  <joint name="subtalar_angle_l" type="revolute">
    <parent link="calcn_l_ankle_angle_l_link" />
    <child link="calcn_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="-1 0 0" />
    <limit lower="-0.35" upper="0.35" effort="100" velocity="10" />
  </joint>
  <link name="calcn_l">
    <visual>
      <origin xyz="0.0569115903 0 -0.0474263253" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.113823181 0.0474263253 0.0331984277" /></geometry>
    </visual>
  </link>
  <joint name="lumbar_extension" type="revolute">
    <parent link="pelvis" />
    <child link="torso_lumbar_extension_link" />
    <origin xyz="0 0 0.0698740132" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-1" upper="0.5" effort="100" velocity="10" />
  </joint>
  <link name="torso_lumbar_extension_link">
  </link>
  <joint name="lumbar_bending" type="revolute">
    <parent link="torso_lumbar_extension_link" />
    <child link="torso_lumbar_bending_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10" />
  </joint>
  <link name="torso_lumbar_bending_link">
  </link>
  <joint name="lumbar_rotation" type="revolute">
    <parent link="torso_lumbar_bending_link" />
    <child link="torso" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10" />
  </joint>
  <link name="torso">
    <visual>
      <origin xyz="0 0 0.221259129" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.110629564 0.156725216 0.230478259" /></geometry>
    </visual>
  </link>
  <joint name="neck_flexion" type="revolute">
    <parent link="torso" />
    <child link="head_neck_flexion_link" />
    <origin xyz="0 0 0.469490804" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-0.8" upper="0.6" effort="100" velocity="10" />
  </joint>
  <link name="head_neck_flexion_link">
  </link>
  <joint name="neck_bending" type="revolute">
    <parent link="head_neck_flexion_link" />
    <child link="head_neck_bending_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10" />
  </joint>
  <link name="head_neck_bending_link">
  </link>
  <joint name="neck_rotation" type="revolute">
    <parent link="head_neck_bending_link" />
    <child link="head" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10" />
  </joint>
  <link name="head">
    <visual>
      <origin xyz="0.0187796322 0 0.122067609" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0938981608 0.0751185286 0.112677793" /></geometry>
    </visual>
  </link>
  <joint name="arm_flex_r" type="revolute">
    <parent link="torso" />
    <child link="humerus_r_arm_flex_r_link" />
    <origin xyz="0 -0.18267575 0.392752863" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-1" upper="2.6" effort="100" velocity="10" />
  </joint>
  <link name="humerus_r_arm_flex_r_link">
  </link>
  <joint name="arm_add_r" type="revolute">
    <parent link="humerus_r_arm_flex_r_link" />
    <child link="humerus_r_arm_add_r_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-2" upper="0.3" effort="100" velocity="10" />
  </joint>
  <link name="humerus_r_arm_add_r_link">
  </link>
  <joint name="arm_rot_r" type="revolute">
    <parent link="humerus_r_arm_add_r_link" />
    <child link="humerus_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10" />
  </joint>
  <link name="humerus_r">
    <visual>
      <origin xyz="0 0 -0.146368888" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0439106664 0.0439106664 0.156126814" /></geometry>
    </visual>
  </link>
  <joint name="elbow_flex_r" type="revolute">
    <parent link="humerus_r" />
    <child link="ulna_r_elbow_flex_r_link" />
    <origin xyz="0 0 -0.292737776" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="0" upper="2.5" effort="100" velocity="10" />
  </joint>
  <link name="ulna_r_elbow_flex_r_link">
  </link>
  <joint name="pro_sup_r" type="revolute">
    <parent link="ulna_r_elbow_flex_r_link" />
    <child link="ulna_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10" />
  </joint>
  <link name="ulna_r">
    <visual>
      <origin xyz="0 0 -0.111812545" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0326836671 0.0326836671 0.12041351" /></geometry>
    </visual>
  </link>
  <joint name="wrist_flex_r" type="revolute">
    <parent link="ulna_r" />
    <child link="hand_r_wrist_flex_r_link" />
    <origin xyz="0 0 -0.223625091" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10" />
  </joint>
  <link name="hand_r_wrist_flex_r_link">
  </link>
  <joint name="wrist_dev_r" type="revolute">
    <parent link="hand_r_wrist_flex_r_link" />
    <child link="hand_r" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-0.4" upper="0.6" effort="100" velocity="10" />
  </joint>
  <link name="hand_r">
    <visual>
      <origin xyz="0 0 -0.0688077203" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0215024126 0.0387043426 0.0688077203" /></geometry>
    </visual>
  </link>
  <joint name="arm_flex_l" type="revolute">
    <parent link="torso" />
    <child link="humerus_l_arm_flex_l_link" />
    <origin xyz="0 0.18267575 0.392752863" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-1" upper="2.6" effort="100" velocity="10" />
  </joint>
  <link name="humerus_l_arm_flex_l_link">
  </link>
  <joint name="arm_add_l" type="revolute">
    <parent link="humerus_l_arm_flex_l_link" />
    <child link="humerus_l_arm_add_l_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="-1 0 0" />
    <limit lower="-2" upper="0.3" effort="100" velocity="10" />
  </joint>
  <link name="humerus_l_arm_add_l_link">
  </link>
  <joint name="arm_rot_l" type="revolute">
    <parent link="humerus_l_arm_add_l_link" />
    <child link="humerus_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 -1" />
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10" />
  </joint>
  <link name="humerus_l">
    <visual>
      <origin xyz="0 0 -0.146368888" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0439106664 0.0439106664 0.156126814" /></geometry>
    </visual>
  </link>
  <joint name="elbow_flex_l" type="revolute">
    <parent link="humerus_l" />
    <child link="ulna_l_elbow_flex_l_link" />
    <origin xyz="0 0 -0.292737776" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="0" upper="2.5" effort="100" velocity="10" />
  </joint>
  <link name="ulna_l_elbow_flex_l_link">
  </link>
  <joint name="pro_sup_l" type="revolute">
    <parent link="ulna_l_elbow_flex_l_link" />
    <child link="ulna_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="0 0 -1" />
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10" />
  </joint>
  <link name="ulna_l">
    <visual>
      <origin xyz="0 0 -0.111812545" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0326836671 0.0326836671 0.12041351" /></geometry>
    </visual>
  </link>
  <joint name="wrist_flex_l" type="revolute">
    <parent link="ulna_l" />
    <child link="hand_l_wrist_flex_l_link" />
    <origin xyz="0 0 -0.223625091" rpy="0 0 0" />
    <axis xyz="0 -1 0" />
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10" />
  </joint>
  <link name="hand_l_wrist_flex_l_link">
  </link>
  <joint name="wrist_dev_l" type="revolute">
    <parent link="hand_l_wrist_flex_l_link" />
    <child link="hand_l" />
    <origin xyz="0 0 0" rpy="0 0 0" />
    <axis xyz="-1 0 0" />
    <limit lower="-0.4" upper="0.6" effort="100" velocity="10" />
  </joint>
  <link name="hand_l">
    <visual>
      <origin xyz="0 0 -0.0688077203" rpy="0 0 0" />
      <geometry><mesh filename="/work/main/urdf/meshes/unit_sphere.stl" scale="0.0215024126 0.0387043426 0.0688077203" /></geometry>
    </visual>
  </link>
</robot>