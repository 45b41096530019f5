<?xml version="1.0"?>
<!-- Anthropomorphic dual arm, 7 DoF per arm, upper arm 0.22 m, forearm 0.28 m.
     Written for bimanual (robots/tools/generate_urdfs.py). -->
<robot name="dual_anthro">
  <link name="torso">
    <inertial><origin xyz="0 0 0.2" rpy="0 0 0"/><mass value="25.0"/><inertia ixx="0.025" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.025"/></inertial>
    <collision><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><box size="0.2 0.24 0.5"/></geometry></collision>
    <collision><origin xyz="0 0 0.6" rpy="0 0 0"/><geometry><sphere radius="0.1"/></geometry></collision>
  </link>
  <joint name="left_shoulder_mount" type="fixed">
    <parent link="torso"/>
    <child link="left_shoulder_base"/>
    <origin xyz="0 0.18 0.45" rpy="0 0 0"/>
  </joint>
  <link name="left_shoulder_base">
  </link>
  <joint name="left_shoulder_flexion" type="revolute">
    <parent link="left_shoulder_base"/>
    <child link="left_shoulder_flexion_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-1.0" upper="3.0" velocity="3.0" effort="60.0"/>
  </joint>
  <link name="left_shoulder_flexion_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00030000000000000003" ixy="0" ixz="0" iyy="0.00030000000000000003" iyz="0" izz="0.00030000000000000003"/></inertial>
  </link>
  <joint name="left_shoulder_abduction" type="revolute">
    <parent link="left_shoulder_flexion_link"/>
    <child link="left_shoulder_abduction_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1.0 0 0"/>
    <limit lower="-0.5" upper="2.8" velocity="3.0" effort="60.0"/>
  </joint>
  <link name="left_shoulder_abduction_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00030000000000000003" ixy="0" ixz="0" iyy="0.00030000000000000003" iyz="0" izz="0.00030000000000000003"/></inertial>
  </link>
  <joint name="left_shoulder_rotation" type="revolute">
    <parent link="left_shoulder_abduction_link"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.5" upper="1.5" velocity="3.0" effort="40.0"/>
  </joint>
  <link name="left_upper_arm">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.0019000000000000004" ixy="0" ixz="0" iyy="0.0019000000000000004" iyz="0" izz="0.0019000000000000004"/></inertial>
    <collision><origin xyz="0 0 -0.11" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.16"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="left_elbow_flexion" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_elbow"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="0" upper="2.6" velocity="3.5" effort="40.0"/>
  </joint>
  <link name="left_elbow">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="0.00020000000000000006" ixy="0" ixz="0" iyy="0.00020000000000000006" iyz="0" izz="0.00020000000000000006"/></inertial>
  </link>
  <joint name="left_wrist_pronation" type="revolute">
    <parent link="left_elbow"/>
    <child link="left_forearm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.5" upper="1.5" velocity="4.0" effort="10.0"/>
  </joint>
  <link name="left_forearm">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.2"/><inertia ixx="0.0012000000000000001" ixy="0" ixz="0" iyy="0.0012000000000000001" iyz="0" izz="0.0012000000000000001"/></inertial>
    <collision><origin xyz="0 0 -0.14" rpy="0 0 0"/><geometry><cylinder radius="0.038" length="0.22000000000000003"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.042"/></geometry></collision>
  </link>
  <joint name="left_wrist_flexion" type="revolute">
    <parent link="left_forearm"/>
    <child link="left_wrist"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-1.2" upper="1.2" velocity="4.0" effort="10.0"/>
  </joint>
  <link name="left_wrist">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="0.00010000000000000003" ixy="0" ixz="0" iyy="0.00010000000000000003" iyz="0" izz="0.00010000000000000003"/></inertial>
  </link>
  <joint name="left_wrist_deviation" type="revolute">
    <parent link="left_wrist"/>
    <child link="left_wrist_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1.0 0 0"/>
    <limit lower="-0.4" upper="0.6" velocity="4.0" effort="10.0"/>
  </joint>
  <link name="left_wrist_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="0.00020000000000000006" ixy="0" ixz="0" iyy="0.00020000000000000006" iyz="0" izz="0.00020000000000000006"/></inertial>
    <collision><origin xyz="0 0 -0.01" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.02"/></geometry></collision>
  </link>
  <joint name="left_palm" type="fixed">
    <parent link="left_wrist_link"/>
    <child link="left_hand"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>
  <link name="left_hand">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.00040000000000000013" ixy="0" ixz="0" iyy="0.00040000000000000013" iyz="0" izz="0.00040000000000000013"/></inertial>
    <collision><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><box size="0.03 0.09 0.1"/></geometry></collision>
  </link>
  <joint name="right_shoulder_mount" type="fixed">
    <parent link="torso"/>
    <child link="right_shoulder_base"/>
    <origin xyz="0 -0.18 0.45" rpy="0 0 0"/>
  </joint>
  <link name="right_shoulder_base">
  </link>
  <joint name="right_shoulder_flexion" type="revolute">
    <parent link="right_shoulder_base"/>
    <child link="right_shoulder_flexion_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-1.0" upper="3.0" velocity="3.0" effort="60.0"/>
  </joint>
  <link name="right_shoulder_flexion_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00030000000000000003" ixy="0" ixz="0" iyy="0.00030000000000000003" iyz="0" izz="0.00030000000000000003"/></inertial>
  </link>
  <joint name="right_shoulder_abduction" type="revolute">
    <parent link="right_shoulder_flexion_link"/>
    <child link="right_shoulder_abduction_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1.0 0 0"/>
    <limit lower="-0.5" upper="2.8" velocity="3.0" effort="60.0"/>
  </joint>
  <link name="right_shoulder_abduction_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00030000000000000003" ixy="0" ixz="0" iyy="0.00030000000000000003" iyz="0" izz="0.00030000000000000003"/></inertial>
  </link>
  <joint name="right_shoulder_rotation" type="revolute">
    <parent link="right_shoulder_abduction_link"/>
    <child link="right_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1.0"/>
    <limit lower="-1.5" upper="1.5" velocity="3.0" effort="40.0"/>
  </joint>
  <link name="right_upper_arm">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.0019000000000000004" ixy="0" ixz="0" iyy="0.0019000000000000004" iyz="0" izz="0.0019000000000000004"/></inertial>
    <collision><origin xyz="0 0 -0.11" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.16"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="right_elbow_flexion" type="revolute">
    <parent link="right_upper_arm"/>
    <child link="right_elbow"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="0" upper="2.6" velocity="3.5" effort="40.0"/>
  </joint>
  <link name="right_elbow">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="0.00020000000000000006" ixy="0" ixz="0" iyy="0.00020000000000000006" iyz="0" izz="0.00020000000000000006"/></inertial>
  </link>
  <joint name="right_wrist_pronation" type="revolute">
    <parent link="right_elbow"/>
    <child link="right_forearm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1.0"/>
    <limit lower="-1.5" upper="1.5" velocity="4.0" effort="10.0"/>
  </joint>
  <link name="right_forearm">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.2"/><inertia ixx="0.0012000000000000001" ixy="0" ixz="0" iyy="0.0012000000000000001" iyz="0" izz="0.0012000000000000001"/></inertial>
    <collision><origin xyz="0 0 -0.14" rpy="0 0 0"/><geometry><cylinder radius="0.038" length="0.22000000000000003"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.042"/></geometry></collision>
  </link>
  <joint name="right_wrist_flexion" type="revolute">
    <parent link="right_forearm"/>
    <child link="right_wrist"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-1.2" upper="1.2" velocity="4.0" effort="10.0"/>
  </joint>
  <link name="right_wrist">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="0.00010000000000000003" ixy="0" ixz="0" iyy="0.00010000000000000003" iyz="0" izz="0.00010000000000000003"/></inertial>
  </link>
  <joint name="right_wrist_deviation" type="revolute">
    <parent link="right_wrist"/>
    <child link="right_wrist_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1.0 0 0"/>
    <limit lower="-0.4" upper="0.6" velocity="4.0" effort="10.0"/>
  </joint>
  <link name="right_wrist_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="0.00020000000000000006" ixy="0" ixz="0" iyy="0.00020000000000000006" iyz="0" izz="0.00020000000000000006"/></inertial>
    <collision><origin xyz="0 0 -0.01" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.02"/></geometry></collision>
  </link>
  <joint name="right_palm" type="fixed">
    <parent link="right_wrist_link"/>
    <child link="right_hand"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>
  <link name="right_hand">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.00040000000000000013" ixy="0" ixz="0" iyy="0.00040000000000000013" iyz="0" izz="0.00040000000000000013"/></inertial>
    <collision><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><box size="0.03 0.09 0.1"/></geometry></collision>
  </link>
</robot>
