<?xml version="1.0"?>
<!-- oymotion_right: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Oymotion/right/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="oymotion_right">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="wrist_link"/>
  <joint name="palm_lower_to_dummy" type="fixed">
    <parent link="base_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.075 -0.01 0" rpy="-1.57079 -1.57079 1.57079"/>
  </joint>
  <link name="base_link">
    <visual><origin xyz="0.016941 -0.000459 0.006808" rpy="-1.570803 0.000004 1.570796"/><geometry><box size="0.04693 0.077618 0.133059"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="ff_proximal_link">
    <visual><origin xyz="-0.016972 -0.000905 -0.005804" rpy="-3.0912 -1.241289 3.141593"/><geometry><cylinder radius="0.00847" length="0.03592"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ff_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="ff_proximal_link"/>
    <origin xyz="-0.03826 -0.011678 -0.023531" rpy="1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="ff_distal_link">
    <visual><origin xyz="-0.0115 -0.0025 -0.0205" rpy="-2.633505 0.121352 1.570796"/><geometry><cylinder radius="0.00847" length="0.047276"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.023 -0.005 -0.041" rpy="0 0 0"/><geometry><sphere radius="0.00847"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ff_distal_joint" type="revolute">
    <parent link="ff_proximal_link"/>
    <child link="ff_distal_link"/>
    <origin xyz="-0.033944 -0.0018093 -0.011608" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="ff_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="ff_tip"/>
  <joint name="ff_tip_joint" type="fixed">
    <parent link="ff_distal_link"/>
    <child link="ff_tip"/>
    <origin xyz="-0.023 -0.005 -0.041" rpy="0 0 0"/>
  </joint>
  <link name="lf_proximal_link">
    <visual><origin xyz="-0.014768 0.001209 -0.005945" rpy="3.065813 -1.188085 3.141593"/><geometry><cylinder radius="0.00847" length="0.031931"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="lf_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="lf_proximal_link"/>
    <origin xyz="-0.033769 -0.011577 0.037146" rpy="1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="lf_distal_link">
    <visual><origin xyz="-0.0085 -0.0025 -0.014" rpy="-2.602875 0.176709 1.570796"/><geometry><cylinder radius="0.00847" length="0.033136"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.017 -0.005 -0.028" rpy="0 0 0"/><geometry><sphere radius="0.00847"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="lf_distal_joint" type="revolute">
    <parent link="lf_proximal_link"/>
    <child link="lf_distal_link"/>
    <origin xyz="-0.029536 0.0024174 -0.01189" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="lf_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="lf_tip"/>
  <joint name="lf_tip_joint" type="fixed">
    <parent link="lf_distal_link"/>
    <child link="lf_tip"/>
    <origin xyz="-0.017 -0.005 -0.028" rpy="0 0 0"/>
  </joint>
  <link name="mf_proximal_link">
    <visual><origin xyz="-0.019144 -0.000254 -0.007337" rpy="-3.129227 -1.204841 3.141593"/><geometry><cylinder radius="0.00847" length="0.041007"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="mf_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="mf_proximal_link"/>
    <origin xyz="-0.041118 -0.015454 -0.0028912" rpy="1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="mf_distal_link">
    <visual><origin xyz="-0.0115 -0.0025 -0.0205" rpy="-2.633505 0.121352 1.570796"/><geometry><cylinder radius="0.00847" length="0.047276"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.023 -0.005 -0.041" rpy="0 0 0"/><geometry><sphere radius="0.00847"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="mf_distal_joint" type="revolute">
    <parent link="mf_proximal_link"/>
    <child link="mf_distal_link"/>
    <origin xyz="-0.038289 -0.00050707 -0.014673" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="mf_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="mf_tip"/>
  <joint name="mf_tip_joint" type="fixed">
    <parent link="mf_distal_link"/>
    <child link="mf_tip"/>
    <origin xyz="-0.023 -0.005 -0.041" rpy="0 0 0"/>
  </joint>
  <link name="rf_proximal_link">
    <visual><origin xyz="-0.016795 0.00095 -0.006292" rpy="3.088689 -1.212372 3.141593"/><geometry><cylinder radius="0.00847" length="0.03592"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="rf_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="rf_proximal_link"/>
    <origin xyz="-0.037956 -0.014704 0.016541" rpy="1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="rf_distal_link">
    <visual><origin xyz="-0.0115 -0.0025 -0.0205" rpy="-2.633505 0.121352 1.570796"/><geometry><cylinder radius="0.00847" length="0.047276"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.023 -0.005 -0.041" rpy="0 0 0"/><geometry><sphere radius="0.00847"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="rf_distal_joint" type="revolute">
    <parent link="rf_proximal_link"/>
    <child link="rf_distal_link"/>
    <origin xyz="-0.03359 0.0018994 -0.012583" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="rf_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="rf_tip"/>
  <joint name="rf_tip_joint" type="fixed">
    <parent link="rf_distal_link"/>
    <child link="rf_tip"/>
    <origin xyz="-0.023 -0.005 -0.041" rpy="0 0 0"/>
  </joint>
  <link name="th_link_1">
    <visual><origin xyz="-0.006717 -0.013219 -0.007043" rpy="-2.720026 1.081259 1.570796"/><geometry><cylinder radius="0.00847" length="0.032831"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="th_joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="th_link_1"/>
    <origin xyz="0.028856 0.014535 -0.018759" rpy="1.5708 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.34" upper="1.571" effort="50" velocity="1"/>
  </joint>
  <link name="th_link_2">
    <visual><origin xyz="-0.014068 -0.002222 -0.007975" rpy="-2.102699 0.271694 1.570796"/><geometry><cylinder radius="0.00847" length="0.032646"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="th_joint_2" type="revolute">
    <parent link="th_link_1"/>
    <child link="th_link_2"/>
    <origin xyz="-0.013434 -0.026438 -0.014086" rpy="-1.5678 -0.21839 -0.00065226"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="th_link_3">
    <visual><origin xyz="-0.0165 -0.0025 0.0025" rpy="0.1487 -1.420425 0"/><geometry><cylinder radius="0.00847" length="0.033749"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.033 -0.005 0.005" rpy="0 0 0"/><geometry><sphere radius="0.00847"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="th_joint_3" type="revolute">
    <parent link="th_link_2"/>
    <child link="th_link_3"/>
    <origin xyz="-0.028136 -0.0044434 -0.01595" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="th_joint_2" multiplier="1.0" offset="0"/>
  </joint>
  <link name="thumb_tip"/>
  <joint name="thumb_tip_joint" type="fixed">
    <parent link="th_link_3"/>
    <child link="thumb_tip"/>
    <origin xyz="-0.033 -0.005 0.005" rpy="0 0 0"/>
  </joint>
</robot>
