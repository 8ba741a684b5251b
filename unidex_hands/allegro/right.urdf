<?xml version="1.0"?>
<!-- allegro_right: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Allegro/right/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="allegro_right">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="base_link">
    <visual><origin xyz="-0.0091 0 -0.0475" rpy="0 0 0"/><geometry><box size="0.0442 0.113 0.121"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="wrist_link"/>
  <joint name="palm_lower_to_dummy" type="fixed">
    <parent link="base_link"/>
    <child link="wrist_link"/>
    <origin xyz="-0.01 -0.0 -0.095" rpy="0 0 0"/>
  </joint>
  <link name="palm">
    <visual><origin xyz="0 0 -0.015" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.0208" length="0.03"/></geometry><material name="unidex_palm"/></visual>
    <visual><origin xyz="0 0 -0.03" rpy="0 0 0"/><geometry><sphere radius="0.0208"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <joint name="palm_joint" type="fixed">
    <parent link="base_link"/>
    <child link="palm"/>
    <origin xyz="0 0 -0.065" rpy="0.00000 -0.00000 0.00000"/>
  </joint>
  <link name="wrist"/>
  <joint name="wrist_joint" type="fixed">
    <parent link="palm"/>
    <child link="wrist"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/>
  </joint>
  <link name="link_0.0">
    <visual><origin xyz="0 0 0.0082" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0164"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_0.0" type="revolute">
    <parent link="base_link"/>
    <child link="link_0.0"/>
    <origin xyz="0 0.0435 -0.001542" rpy="-0.08726646255 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_1.0">
    <visual><origin xyz="0 0 0.027" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.054"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_1.0" type="revolute">
    <parent link="link_0.0"/>
    <child link="link_1.0"/>
    <origin xyz="0 0 0.0164"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_2.0">
    <visual><origin xyz="0 0 0.0192" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0384"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_2.0" type="revolute">
    <parent link="link_1.0"/>
    <child link="link_2.0"/>
    <origin xyz="0 0 0.054"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_3.0">
    <visual><origin xyz="0 0 0.01935" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0387"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.0387" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_3.0" type="revolute">
    <parent link="link_2.0"/>
    <child link="link_3.0"/>
    <origin xyz="0 0 0.0384"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_11.0_tip"/>
  <joint name="joint_3.0_tip" type="fixed">
    <parent link="link_3.0"/>
    <child link="link_11.0_tip"/>
    <origin xyz="0 0 0.0387" rpy="0 0 0"/>
  </joint>
  <link name="link_4.0">
    <visual><origin xyz="0 0 0.0082" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0164"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_4.0" type="revolute">
    <parent link="base_link"/>
    <child link="link_4.0"/>
    <origin xyz="0 0 0.0007" rpy="0.0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_5.0">
    <visual><origin xyz="0 0 0.027" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.054"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_5.0" type="revolute">
    <parent link="link_4.0"/>
    <child link="link_5.0"/>
    <origin xyz="0 0 0.0164"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_6.0">
    <visual><origin xyz="0 0 0.0192" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0384"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_6.0" type="revolute">
    <parent link="link_5.0"/>
    <child link="link_6.0"/>
    <origin xyz="0 0 0.054"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_7.0">
    <visual><origin xyz="0 0 0.01935" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0387"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.0387" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_7.0" type="revolute">
    <parent link="link_6.0"/>
    <child link="link_7.0"/>
    <origin xyz="0 0 0.0384"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_7.0_tip"/>
  <joint name="joint_7.0_tip" type="fixed">
    <parent link="link_7.0"/>
    <child link="link_7.0_tip"/>
    <origin xyz="0 0 0.0387" rpy="0 0 0"/>
  </joint>
  <link name="link_8.0">
    <visual><origin xyz="0 0 0.0082" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0164"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_8.0" type="revolute">
    <parent link="base_link"/>
    <child link="link_8.0"/>
    <origin xyz="0 -0.0435 -0.001542" rpy="0.08726646255 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_9.0">
    <visual><origin xyz="0 0 0.027" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.054"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_9.0" type="revolute">
    <parent link="link_8.0"/>
    <child link="link_9.0"/>
    <origin xyz="0 0 0.0164"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_10.0">
    <visual><origin xyz="0 0 0.0192" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0384"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_10.0" type="revolute">
    <parent link="link_9.0"/>
    <child link="link_10.0"/>
    <origin xyz="0 0 0.054"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_11.0">
    <visual><origin xyz="0 0 0.01935" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0387"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.0387" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_11.0" type="revolute">
    <parent link="link_10.0"/>
    <child link="link_11.0"/>
    <origin xyz="0 0 0.0384"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_3.0_tip"/>
  <joint name="joint_11.0_tip" type="fixed">
    <parent link="link_11.0"/>
    <child link="link_3.0_tip"/>
    <origin xyz="0 0 0.0387" rpy="0 0 0"/>
  </joint>
  <link name="link_12.0">
    <visual><origin xyz="-0.0135 0.0025 0.01995" rpy="0.5913 -0.124663 -1.570796"/><geometry><cylinder radius="0.013" length="0.048436"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_12.0" type="revolute">
    <parent link="base_link"/>
    <child link="link_12.0"/>
    <origin xyz="-0.0182 0.019333 -0.045987" rpy="0 -1.65806278845 -1.5707963259"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.263" upper="1.396" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_13.0">
    <visual><origin xyz="0 0 0.00885" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0177"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_13.0" type="revolute">
    <parent link="link_12.0"/>
    <child link="link_13.0"/>
    <origin xyz="-0.027 0.005 0.0399"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.105" upper="1.163" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_14.0">
    <visual><origin xyz="0 0 0.0257" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0514"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_14.0" type="revolute">
    <parent link="link_13.0"/>
    <child link="link_14.0"/>
    <origin xyz="0 0 0.0177"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_15.0">
    <visual><origin xyz="0 0 0.02715" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.013" length="0.0543"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.0543" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="joint_15.0" type="revolute">
    <parent link="link_14.0"/>
    <child link="link_15.0"/>
    <origin xyz="0 0 0.0514"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" effort="10" velocity="3.14"/>
  </joint>
  <link name="link_15.0_tip"/>
  <joint name="joint_15.0_tip" type="fixed">
    <parent link="link_15.0"/>
    <child link="link_15.0_tip"/>
    <origin xyz="0 0 0.0543" rpy="0 0 0"/>
  </joint>
</robot>
