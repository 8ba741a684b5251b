<?xml version="1.0"?>
<!-- oymotion_left: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Oymotion/left/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="oymotion_left">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="wrist_link"/>
  <joint name="palm_lower_to_dummy" type="fixed">
    <parent link="base_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.075 -0.01 0" rpy="-1.57079 -1.57079 1.57079"/>
  </joint>
  <link name="base_link">
    <visual><origin xyz="0.016984 -0.000482 -0.000565" rpy="-1.570803 0.000004 1.570796"/><geometry><box size="0.046562 0.07692 0.132648"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="ff_proximal_link">
    <visual><origin xyz="-0.016972 0.000905 -0.005804" rpy="3.091201 -1.241291 3.141593"/><geometry><cylinder radius="0.008309" length="0.035919"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ff_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="ff_proximal_link"/>
    <origin xyz="-0.0377556660538394 -0.0111460376101036 0.0295864263353789" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="ff_distal_link">
    <visual><origin xyz="-0.0115 -0.001 -0.0205" rpy="-2.630869 0.048742 1.570796"/><geometry><cylinder radius="0.008309" length="0.047053"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.023 -0.002 -0.041" rpy="0 0 0"/><geometry><sphere radius="0.008309"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="ff_distal_joint" type="revolute">
    <parent link="ff_proximal_link"/>
    <child link="ff_distal_link"/>
    <origin xyz="-0.0339437906468489 0.00180926366576984 -0.0116078285559355" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="ff_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="ff_tip"/>
  <joint name="ff_tip_joint" type="fixed">
    <parent link="ff_distal_link"/>
    <child link="ff_tip"/>
    <origin xyz="-0.023 -0.002 -0.041" rpy="0 0 0"/>
  </joint>
  <link name="mf_proximal_link">
    <visual><origin xyz="-0.019145 0.000254 -0.007336" rpy="3.129227 -1.204846 3.141593"/><geometry><cylinder radius="0.008309" length="0.041007"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="mf_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="mf_proximal_link"/>
    <origin xyz="-0.0410314404503972 -0.0154540567129448 0.00939064039356894" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="mf_distal_link">
    <visual><origin xyz="-0.0115 0 -0.0205" rpy="-2.630362 0 1.570796"/><geometry><cylinder radius="0.008309" length="0.047011"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.023 0 -0.041" rpy="0 0 0"/><geometry><sphere radius="0.008309"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="mf_distal_joint" type="revolute">
    <parent link="mf_proximal_link"/>
    <child link="mf_distal_link"/>
    <origin xyz="-0.0382891866777801 0.000507072878368063 -0.0146728724788626" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="mf_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="mf_tip"/>
  <joint name="mf_tip_joint" type="fixed">
    <parent link="mf_distal_link"/>
    <child link="mf_tip"/>
    <origin xyz="-0.023 0 -0.041" rpy="0 0 0"/>
  </joint>
  <link name="rf_proximal_link">
    <visual><origin xyz="-0.016795 -0.00095 -0.006291" rpy="-3.088689 -1.212379 3.141593"/><geometry><cylinder radius="0.008309" length="0.035919"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="rf_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="rf_proximal_link"/>
    <origin xyz="-0.0383008504588008 -0.0147040752297879 -0.0104506200605121" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="rf_distal_link">
    <visual><origin xyz="-0.01 -0.0005 -0.0205" rpy="-2.687866 0.024385 1.570796"/><geometry><cylinder radius="0.008309" length="0.045629"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.02 -0.001 -0.041" rpy="0 0 0"/><geometry><sphere radius="0.008309"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="rf_distal_joint" type="revolute">
    <parent link="rf_proximal_link"/>
    <child link="rf_distal_link"/>
    <origin xyz="-0.0335896805349915 -0.00189937762198306 -0.0125825978441605" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="rf_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="rf_tip"/>
  <joint name="rf_tip_joint" type="fixed">
    <parent link="rf_distal_link"/>
    <child link="rf_tip"/>
    <origin xyz="-0.020 -0.001 -0.041" rpy="0 0 0"/>
  </joint>
  <link name="lf_proximal_link">
    <visual><origin xyz="-0.014768 -0.001209 -0.005945" rpy="-3.065814 -1.188103 3.141593"/><geometry><cylinder radius="0.008309" length="0.031931"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="lf_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="lf_proximal_link"/>
    <origin xyz="-0.0345346620516296 -0.012142879486419 -0.030716462904227" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="lf_distal_link">
    <visual><origin xyz="-0.0055 0 -0.015" rpy="-2.790148 0 1.570796"/><geometry><cylinder radius="0.008309" length="0.031953"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.011 0 -0.03" rpy="0 0 0"/><geometry><sphere radius="0.008309"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="lf_distal_joint" type="revolute">
    <parent link="lf_proximal_link"/>
    <child link="lf_distal_link"/>
    <origin xyz="-0.0295364571810051 -0.00241739737627786 -0.0118895904451199" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.23" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="lf_proximal_joint" multiplier="1.0" offset="0"/>
  </joint>
  <link name="lf_tip"/>
  <joint name="lf_tip_joint" type="fixed">
    <parent link="lf_distal_link"/>
    <child link="lf_tip"/>
    <origin xyz="-0.011 0 -0.03" rpy="0 0 0"/>
  </joint>
  <link name="th_link_1">
    <visual><origin xyz="0.00555 -0.008354 -0.012814" rpy="2.793539 0.57774 1.570796"/><geometry><cylinder radius="0.008309" length="0.032545"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="th_joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="th_link_1"/>
    <origin xyz="0.029051 0.014491 0.018757" rpy="-3.1286 -0.058183 1.3516"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.34" upper="1.571" effort="50" velocity="1"/>
  </joint>
  <link name="th_link_2">
    <visual><origin xyz="-0.020596 -0.003397 0.003817" rpy="0.160761 -1.387529 0"/><geometry><cylinder radius="0.008309" length="0.042441"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="th_joint_2" type="revolute">
    <parent link="th_link_1"/>
    <child link="th_link_2"/>
    <origin xyz="0.0111 -0.016708 -0.025628" rpy="3.0805 0.013542 1.57"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.34" effort="50" velocity="1"/>
  </joint>
  <link name="th_link_3">
    <visual><origin xyz="-0.0115 0 0.0025" rpy="0 -1.356736 0"/><geometry><cylinder radius="0.008309" length="0.023537"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.023 0 0.005" rpy="0 0 0"/><geometry><sphere radius="0.008309"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="th_joint_3" type="revolute">
    <parent link="th_link_2"/>
    <child link="th_link_3"/>
    <origin xyz="-0.0411917266208989 -0.00679344772831358 0.00763478691200919" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.34" effort="50" velocity="1"/>
    <mimic joint="th_joint_2" multiplier="1.0" offset="0"/>
  </joint>
  <link name="thumb_tip"/>
  <joint name="thumb_tip_joint" type="fixed">
    <parent link="th_link_3"/>
    <child link="thumb_tip"/>
    <origin xyz="-0.023 0 0.005" rpy="0 0 0"/>
  </joint>
</robot>
