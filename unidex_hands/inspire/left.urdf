<?xml version="1.0"?>
<!-- inspire_left: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Inspire/left/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="inspire_left">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="hand_base_link">
    <visual><origin xyz="-0.008337 -0.06855 0.00339" rpy="-1.570796 0.000003 -3.141593"/><geometry><box size="0.032636 0.073147 0.152491"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="thumb_proximal_base">
    <visual><origin xyz="0.004993 0.004912 -0.00445" rpy="2.495942 -0.834717 1.570796"/><geometry><cylinder radius="0.007695" length="0.016597"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_proximal_yaw_joint" type="revolute">
    <parent link="hand_base_link"/>
    <child link="thumb_proximal_base"/>
    <origin xyz="-0.01696 -0.0691 0.02045" rpy="1.5708 -1.5708 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.308" effort="1" velocity="0.5"/>
  </joint>
  <link name="thumb_proximal">
    <visual><origin xyz="0.022035 -0.017277 -0.0004" rpy="2.235865 1.547648 1.570796"/><geometry><cylinder radius="0.007695" length="0.056006"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_proximal_pitch_joint" type="revolute">
    <parent link="thumb_proximal_base"/>
    <child link="thumb_proximal"/>
    <origin xyz="0.0099867 0.0098242 -0.0089" rpy="-1.5708 0 0.16939"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="0.6" effort="1" velocity="0.5"/>
  </joint>
  <link name="thumb_intermediate">
    <visual><origin xyz="0.010124 -0.005078 -0.0006" rpy="2.038491 1.453185 1.570796"/><geometry><cylinder radius="0.007695" length="0.022684"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_intermediate_joint" type="revolute">
    <parent link="thumb_proximal"/>
    <child link="thumb_intermediate"/>
    <origin xyz="0.04407 -0.034553 -0.0008" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="0.8" effort="1" velocity="0.5"/>
    <mimic joint="thumb_proximal_pitch_joint" multiplier="1.334" offset="0"/>
  </joint>
  <link name="thumb_distal">
    <visual><origin xyz="0.0101 -0.007 -0.003" rpy="2.216876 1.165905 1.570796"/><geometry><cylinder radius="0.007695" length="0.025299"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.0202 -0.014 -0.006" rpy="0 0 0"/><geometry><sphere radius="0.007695"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_distal_joint" type="revolute">
    <parent link="thumb_intermediate"/>
    <child link="thumb_distal"/>
    <origin xyz="0.020248 -0.010156 -0.0012" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="0.4" effort="1" velocity="0.5"/>
    <mimic joint="thumb_proximal_pitch_joint" multiplier="0.667" offset="0"/>
  </joint>
  <link name="index_proximal">
    <visual><origin xyz="-0.001307 -0.016013 -0.0005" rpy="-3.060198 1.539582 1.570796"/><geometry><cylinder radius="0.007695" length="0.032148"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="index_proximal_joint" type="revolute">
    <parent link="hand_base_link"/>
    <child link="index_proximal"/>
    <origin xyz="0.00028533 -0.13653 0.032268" rpy="-0.034907 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.47" effort="1" velocity="0.5"/>
  </joint>
  <link name="index_intermediate">
    <visual><origin xyz="-0.0004 -0.0225 -0.0025" rpy="-3.123925 1.460139 1.570796"/><geometry><cylinder radius="0.007695" length="0.045284"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0008 -0.045 -0.005" rpy="0 0 0"/><geometry><sphere radius="0.007695"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="index_intermediate_joint" type="revolute">
    <parent link="index_proximal"/>
    <child link="index_intermediate"/>
    <origin xyz="-0.0026138 -0.032026 -0.001" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.04545" upper="1.56" effort="1" velocity="0.5"/>
    <mimic joint="index_proximal_joint" multiplier="1.06399" offset="-0.04545"/>
  </joint>
  <link name="middle_proximal">
    <visual><origin xyz="-0.001211 -0.016021 -0.0005" rpy="-3.066154 1.539596 1.570796"/><geometry><cylinder radius="0.007695" length="0.032148"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="middle_proximal_joint" type="revolute">
    <parent link="hand_base_link"/>
    <child link="middle_proximal"/>
    <origin xyz="0.00028533 -0.1371 0.01295" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.47" effort="1" velocity="0.5"/>
  </joint>
  <link name="middle_intermediate">
    <visual><origin xyz="-0.0005 -0.024 -0.0025" rpy="-3.120874 1.467004 1.570796"/><geometry><cylinder radius="0.007695" length="0.04827"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.001 -0.048 -0.005" rpy="0 0 0"/><geometry><sphere radius="0.007695"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="middle_intermediate_joint" type="revolute">
    <parent link="middle_proximal"/>
    <child link="middle_intermediate"/>
    <origin xyz="-0.0024229 -0.032041 -0.001" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.04545" upper="1.56" effort="1" velocity="0.5"/>
    <mimic joint="middle_proximal_joint" multiplier="1.06399" offset="-0.04545"/>
  </joint>
  <link name="ring_proximal">
    <visual><origin xyz="-0.001211 -0.016021 -0.0005" rpy="-3.066154 1.539596 1.570796"/><geometry><cylinder radius="0.007695" length="0.032148"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ring_proximal_joint" type="revolute">
    <parent link="hand_base_link"/>
    <child link="ring_proximal"/>
    <origin xyz="0.00028533 -0.13691 -0.0062872" rpy="0.05236 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.47" effort="1" velocity="0.5"/>
  </joint>
  <link name="ring_intermediate">
    <visual><origin xyz="-0.0004 -0.0225 -0.0025" rpy="-3.123925 1.460139 1.570796"/><geometry><cylinder radius="0.007695" length="0.045284"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0008 -0.045 -0.005" rpy="0 0 0"/><geometry><sphere radius="0.007695"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ring_intermediate_joint" type="revolute">
    <parent link="ring_proximal"/>
    <child link="ring_intermediate"/>
    <origin xyz="-0.0024229 -0.032041 -0.001" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.04545" upper="1.56" effort="1" velocity="0.5"/>
    <mimic joint="ring_proximal_joint" multiplier="1.06399" offset="-0.04545"/>
  </joint>
  <link name="pinky_proximal">
    <visual><origin xyz="-0.001211 -0.016021 -0.0005" rpy="-3.066154 1.539596 1.570796"/><geometry><cylinder radius="0.007695" length="0.032148"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="pinky_proximal_joint" type="revolute">
    <parent link="hand_base_link"/>
    <child link="pinky_proximal"/>
    <origin xyz="0.00028533 -0.13571 -0.025488" rpy="0.10472 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.47" effort="1" velocity="0.5"/>
  </joint>
  <link name="pinky_intermediate">
    <visual><origin xyz="-0.0004 -0.0185 -0.0025" rpy="-3.120169 1.436475 1.570796"/><geometry><cylinder radius="0.007695" length="0.037345"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0008 -0.037 -0.005" rpy="0 0 0"/><geometry><sphere radius="0.007695"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="pinky_intermediate_joint" type="revolute">
    <parent link="pinky_proximal"/>
    <child link="pinky_intermediate"/>
    <origin xyz="-0.0024229 -0.032041 -0.001" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.04545" upper="1.56" effort="1" velocity="0.5"/>
    <mimic joint="pinky_proximal_joint" multiplier="1.06399" offset="-0.04545"/>
  </joint>
  <link name="thumb_tip"/>
  <joint name="thumb_tip_joint" type="fixed">
    <parent link="thumb_distal"/>
    <child link="thumb_tip"/>
    <origin xyz="0.0202 -0.0140 -0.006" rpy="0 0 0"/>
  </joint>
  <link name="index_tip"/>
  <joint name="index_tip_joint" type="fixed">
    <parent link="index_intermediate"/>
    <child link="index_tip"/>
    <origin xyz="-0.0008 -0.045 -0.005" rpy="0 0 0"/>
  </joint>
  <link name="middle_tip"/>
  <joint name="middle_tip_joint" type="fixed">
    <parent link="middle_intermediate"/>
    <child link="middle_tip"/>
    <origin xyz="-0.001 -0.048 -0.005" rpy="0 0 0"/>
  </joint>
  <link name="ring_tip"/>
  <joint name="ring_tip_joint" type="fixed">
    <parent link="ring_intermediate"/>
    <child link="ring_tip"/>
    <origin xyz="-0.0008 -0.045 -0.005" rpy="0 0 0"/>
  </joint>
  <link name="pinky_tip"/>
  <joint name="pinky_tip_joint" type="fixed">
    <parent link="pinky_intermediate"/>
    <child link="pinky_tip"/>
    <origin xyz="-0.0008 -0.037 -0.005" rpy="0 0 0"/>
  </joint>
</robot>
