<?xml version="1.0"?>
<!-- Two Franka Emika Panda arms on a fixed torso. Written for bimanual from the
     published DH parameters and limits (robots/tools/generate_urdfs.py). -->
<robot name="dual_panda">
  <link name="torso">
    <inertial><origin xyz="-0.1 0 0.5" rpy="0 0 0"/><mass value="30.0"/><inertia ixx="0.030000000000000006" ixy="0" ixz="0" iyy="0.030000000000000006" iyz="0" izz="0.030000000000000006"/></inertial>
    <collision><origin xyz="-0.18 0 0.5" rpy="0 0 0"/><geometry><box size="0.25 0.3 1.0"/></geometry></collision>
    <collision><origin xyz="-0.05 0 0.975" rpy="0 0 0"/><geometry><box size="0.2 0.72 0.05"/></geometry></collision>
  </link>
  <joint name="left_mount" type="fixed">
    <parent link="torso"/>
    <child link="left_link0"/>
    <origin xyz="0 0.25 1.0" rpy="0 0 0"/>
  </joint>
  <link name="left_link0">
    <inertial><origin xyz="-0.025 0 0.05" rpy="0 0 0"/><mass value="2.8"/><inertia ixx="0.0028" ixy="0" ixz="0" iyy="0.0028" iyz="0" izz="0.0028"/></inertial>
    <collision><origin xyz="-0.02 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.12"/></geometry></collision>
  </link>
  <joint name="left_joint1" type="revolute">
    <parent link="left_link0"/>
    <child link="left_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="left_link1">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.97"/><inertia ixx="0.0049700000000000005" ixy="0" ixz="0" iyy="0.0049700000000000005" iyz="0" izz="0.0049700000000000005"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.14"/></geometry></collision>
  </link>
  <joint name="left_joint2" type="revolute">
    <parent link="left_link1"/>
    <child link="left_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="left_link2">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.646"/><inertia ixx="0.0006460000000000001" ixy="0" ixz="0" iyy="0.0006460000000000001" iyz="0" izz="0.0006460000000000001"/></inertial>
    <collision><origin xyz="0 -0.07 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.065" length="0.14"/></geometry></collision>
  </link>
  <joint name="left_joint3" type="revolute">
    <parent link="left_link2"/>
    <child link="left_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="left_link3">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.229"/><inertia ixx="0.003229000000000001" ixy="0" ixz="0" iyy="0.003229000000000001" iyz="0" izz="0.003229000000000001"/></inertial>
    <collision><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="left_joint4" type="revolute">
    <parent link="left_link3"/>
    <child link="left_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="left_link4">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.588"/><inertia ixx="0.0035880000000000005" ixy="0" ixz="0" iyy="0.0035880000000000005" iyz="0" izz="0.0035880000000000005"/></inertial>
    <collision><origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.065"/></geometry></collision>
  </link>
  <joint name="left_joint5" type="revolute">
    <parent link="left_link4"/>
    <child link="left_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="left_link5">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.226"/><inertia ixx="0.001226" ixy="0" ixz="0" iyy="0.001226" iyz="0" izz="0.001226"/></inertial>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.16"/></geometry></collision>
    <collision><origin xyz="0 0.05 -0.02" rpy="0 0 0"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <joint name="left_joint6" type="revolute">
    <parent link="left_link5"/>
    <child link="left_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="left_link6">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.667"/><inertia ixx="0.001667" ixy="0" ixz="0" iyy="0.001667" iyz="0" izz="0.001667"/></inertial>
    <collision><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><sphere radius="0.065"/></geometry></collision>
  </link>
  <joint name="left_joint7" type="revolute">
    <parent link="left_link6"/>
    <child link="left_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="left_link7">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.736"/><inertia ixx="0.0007360000000000001" ixy="0" ixz="0" iyy="0.0007360000000000001" iyz="0" izz="0.0007360000000000001"/></inertial>
    <collision><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="left_flange" type="fixed">
    <parent link="left_link7"/>
    <child link="left_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="left_link8">
  </link>
  <joint name="left_hand_mount" type="fixed">
    <parent link="left_link8"/>
    <child link="left_hand_body"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="left_hand_body">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="0.733"/><inertia ixx="0.0007330000000000001" ixy="0" ixz="0" iyy="0.0007330000000000001" iyz="0" izz="0.0007330000000000001"/></inertial>
    <collision><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><box size="0.06 0.2 0.08"/></geometry></collision>
  </link>
  <joint name="left_tcp" type="fixed">
    <parent link="left_hand_body"/>
    <child link="left_hand"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <link name="left_hand">
    <collision><origin xyz="0 0 -0.02" rpy="0 0 0"/><geometry><box size="0.02 0.08 0.04"/></geometry></collision>
  </link>
  <joint name="right_mount" type="fixed">
    <parent link="torso"/>
    <child link="right_link0"/>
    <origin xyz="0 -0.25 1.0" rpy="0 0 0"/>
  </joint>
  <link name="right_link0">
    <inertial><origin xyz="-0.025 0 0.05" rpy="0 0 0"/><mass value="2.8"/><inertia ixx="0.0028" ixy="0" ixz="0" iyy="0.0028" iyz="0" izz="0.0028"/></inertial>
    <collision><origin xyz="-0.02 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.12"/></geometry></collision>
  </link>
  <joint name="right_joint1" type="revolute">
    <parent link="right_link0"/>
    <child link="right_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="right_link1">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.97"/><inertia ixx="0.0049700000000000005" ixy="0" ixz="0" iyy="0.0049700000000000005" iyz="0" izz="0.0049700000000000005"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.14"/></geometry></collision>
  </link>
  <joint name="right_joint2" type="revolute">
    <parent link="right_link1"/>
    <child link="right_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="right_link2">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.646"/><inertia ixx="0.0006460000000000001" ixy="0" ixz="0" iyy="0.0006460000000000001" iyz="0" izz="0.0006460000000000001"/></inertial>
    <collision><origin xyz="0 -0.07 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.065" length="0.14"/></geometry></collision>
  </link>
  <joint name="right_joint3" type="revolute">
    <parent link="right_link2"/>
    <child link="right_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="right_link3">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.229"/><inertia ixx="0.003229000000000001" ixy="0" ixz="0" iyy="0.003229000000000001" iyz="0" izz="0.003229000000000001"/></inertial>
    <collision><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="right_joint4" type="revolute">
    <parent link="right_link3"/>
    <child link="right_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="right_link4">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.588"/><inertia ixx="0.0035880000000000005" ixy="0" ixz="0" iyy="0.0035880000000000005" iyz="0" izz="0.0035880000000000005"/></inertial>
    <collision><origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.065"/></geometry></collision>
  </link>
  <joint name="right_joint5" type="revolute">
    <parent link="right_link4"/>
    <child link="right_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="right_link5">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.226"/><inertia ixx="0.001226" ixy="0" ixz="0" iyy="0.001226" iyz="0" izz="0.001226"/></inertial>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.16"/></geometry></collision>
    <collision><origin xyz="0 0.05 -0.02" rpy="0 0 0"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <joint name="right_joint6" type="revolute">
    <parent link="right_link5"/>
    <child link="right_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="right_link6">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.667"/><inertia ixx="0.001667" ixy="0" ixz="0" iyy="0.001667" iyz="0" izz="0.001667"/></inertial>
    <collision><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><sphere radius="0.065"/></geometry></collision>
  </link>
  <joint name="right_joint7" type="revolute">
    <parent link="right_link6"/>
    <child link="right_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="right_link7">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.736"/><inertia ixx="0.0007360000000000001" ixy="0" ixz="0" iyy="0.0007360000000000001" iyz="0" izz="0.0007360000000000001"/></inertial>
    <collision><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="right_flange" type="fixed">
    <parent link="right_link7"/>
    <child link="right_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="right_link8">
  </link>
  <joint name="right_hand_mount" type="fixed">
    <parent link="right_link8"/>
    <child link="right_hand_body"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="right_hand_body">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="0.733"/><inertia ixx="0.0007330000000000001" ixy="0" ixz="0" iyy="0.0007330000000000001" iyz="0" izz="0.0007330000000000001"/></inertial>
    <collision><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><box size="0.06 0.2 0.08"/></geometry></collision>
  </link>
  <joint name="right_tcp" type="fixed">
    <parent link="right_hand_body"/>
    <child link="right_hand"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <link name="right_hand">
    <collision><origin xyz="0 0 -0.02" rpy="0 0 0"/><geometry><box size="0.02 0.08 0.04"/></geometry></collision>
  </link>
</robot>
