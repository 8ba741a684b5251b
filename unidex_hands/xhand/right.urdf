<?xml version="1.0"?>
<!-- xhand_right: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Xhand/right/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="xhand_right">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="hand_link">
    <visual><origin xyz="-0.00475 0.00475 -0.0541" rpy="-3.14159 0 1.570803"/><geometry><box size="0.025679 0.078679 0.124379"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="right_hand_ee_link"/>
  <joint name="right_hand_ee_joint" type="fixed">
    <parent link="hand_link"/>
    <child link="right_hand_ee_link"/>
    <origin xyz="0 0 -0.065" rpy="0 0 0"/>
  </joint>
  <link name="right_hand_thumb_bend_link">
    <visual><origin xyz="0.014299 0.004159 0.00089" rpy="-0.282513 1.508637 0"/><geometry><cylinder radius="0.008089" length="0.029837"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_bend_joint" type="revolute">
    <parent link="hand_link"/>
    <child link="right_hand_thumb_bend_link"/>
    <origin xyz="0.0228 0.0095 -0.0305" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.83" effort="1.1" velocity="8.63"/>
  </joint>
  <link name="right_hand_thumb_rota_link1">
    <visual><origin xyz="0.02765 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.008089" length="0.0553"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_rota_joint1" type="revolute">
    <parent link="right_hand_thumb_bend_link"/>
    <child link="right_hand_thumb_rota_link1"/>
    <origin xyz="0.028599 0.0083177 0.00178" rpy="0.2618 0 0.0407"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.05" upper="1.57" effort="1.1" velocity="8.63"/>
  </joint>
  <link name="right_hand_thumb_rota_link2">
    <visual><origin xyz="0.025201 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.008089" length="0.050402"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.050402 0 0" rpy="0 0 0"/><geometry><sphere radius="0.008089"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="thumb_rota_joint2" type="revolute">
    <parent link="right_hand_thumb_rota_link1"/>
    <child link="right_hand_thumb_rota_link2"/>
    <origin xyz="0.0553 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.175" upper="1.83" effort="0.4" velocity="14.38"/>
  </joint>
  <link name="thumb_rota_tip"/>
  <joint name="thumb_rota_joint3" type="fixed">
    <parent link="right_hand_thumb_rota_link2"/>
    <child link="thumb_rota_tip"/>
    <origin xyz="0.0504024546888781 0 0" rpy="0 0 0"/>
  </joint>
  <link name="right_hand_index_bend_link">
    <visual><origin xyz="0 0 -0.0089" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0178"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="index_bend_joint" type="revolute">
    <parent link="hand_link"/>
    <child link="right_hand_index_bend_link"/>
    <origin xyz="0.0265 0.0065 -0.0899" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.175" upper="0.175" effort="0.4" velocity="14.38"/>
  </joint>
  <link name="right_hand_index_rota_link1">
    <visual><origin xyz="0 0 -0.0279" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0558"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="index_joint1" type="revolute">
    <parent link="right_hand_index_bend_link"/>
    <child link="right_hand_index_rota_link1"/>
    <origin xyz="0 0 -0.0178" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="1.1" velocity="8.63"/>
  </joint>
  <link name="right_hand_index_rota_link2">
    <visual><origin xyz="0 0 -0.02125" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0425"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 -0.0425" rpy="0 0 0"/><geometry><sphere radius="0.008089"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="index_joint2" type="revolute">
    <parent link="right_hand_index_rota_link1"/>
    <child link="right_hand_index_rota_link2"/>
    <origin xyz="0 0 -0.0558" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="0.4" velocity="14.38"/>
  </joint>
  <link name="index_rota_tip"/>
  <joint name="index_rota_joint3" type="fixed">
    <parent link="right_hand_index_rota_link2"/>
    <child link="index_rota_tip"/>
    <origin xyz="0 0 -0.0424999999999993" rpy="0 0 0"/>
  </joint>
  <link name="right_hand_mid_link1">
    <visual><origin xyz="0 0 -0.0279" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0558"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="mid_joint1" type="revolute">
    <parent link="hand_link"/>
    <child link="right_hand_mid_link1"/>
    <origin xyz="0.004 0.0065 -0.1082" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="1.1" velocity="8.63"/>
  </joint>
  <link name="right_hand_mid_link2">
    <visual><origin xyz="0 0 -0.021053" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.042107"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 -0.042107" rpy="0 0 0"/><geometry><sphere radius="0.008089"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="mid_joint2" type="revolute">
    <parent link="right_hand_mid_link1"/>
    <child link="right_hand_mid_link2"/>
    <origin xyz="0 0 -0.0558" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.94" effort="0.4" velocity="14.38"/>
  </joint>
  <link name="mid_tip"/>
  <joint name="mid_joint3" type="fixed">
    <parent link="right_hand_mid_link2"/>
    <child link="mid_tip"/>
    <origin xyz="0 0 -0.042107" rpy="0 0 0"/>
  </joint>
  <link name="right_hand_ring_link1">
    <visual><origin xyz="0 0 -0.0279" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0558"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ring_joint1" type="revolute">
    <parent link="hand_link"/>
    <child link="right_hand_ring_link1"/>
    <origin xyz="-0.016 0.0065 -0.1052" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="1.1" velocity="8.63"/>
  </joint>
  <link name="right_hand_ring_link2">
    <visual><origin xyz="0 0 -0.02125" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0425"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 -0.0425" rpy="0 0 0"/><geometry><sphere radius="0.008089"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ring_joint2" type="revolute">
    <parent link="right_hand_ring_link1"/>
    <child link="right_hand_ring_link2"/>
    <origin xyz="0 0 -0.0558" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="0.4" velocity="14.38"/>
  </joint>
  <link name="ring_tip"/>
  <joint name="ring_joint3" type="fixed">
    <parent link="right_hand_ring_link2"/>
    <child link="ring_tip"/>
    <origin xyz="0 0 -0.0424999999999994" rpy="0 0 0"/>
  </joint>
  <link name="right_hand_pinky_link1">
    <visual><origin xyz="0 0 -0.0279" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0558"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="pinky_joint1" type="revolute">
    <parent link="hand_link"/>
    <child link="right_hand_pinky_link1"/>
    <origin xyz="-0.036 0.0065 -0.1022" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="1.1" velocity="8.63"/>
  </joint>
  <link name="right_hand_pinky_link2">
    <visual><origin xyz="0 0 -0.02125" rpy="3.141593 0 1.570796"/><geometry><cylinder radius="0.008089" length="0.0425"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 -0.0425" rpy="0 0 0"/><geometry><sphere radius="0.008089"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="pinky_joint2" type="revolute">
    <parent link="right_hand_pinky_link1"/>
    <child link="right_hand_pinky_link2"/>
    <origin xyz="0 0 -0.0558" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.92" effort="0.4" velocity="14.38"/>
  </joint>
  <link name="pinky_tip"/>
  <joint name="pinky_joint3" type="fixed">
    <parent link="right_hand_pinky_link2"/>
    <child link="pinky_tip"/>
    <origin xyz="0 0 -0.0425" rpy="0 0 0"/>
  </joint>
</robot>
