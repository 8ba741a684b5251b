<?xml version="1.0"?>
<!-- wuji_left: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Wuji/left/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="wuji_left">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="base_link">
    <visual><origin xyz="0.045958 -0.000968 0.002284" rpy="1.570796 0 1.570796"/><geometry><box size="0.037042 0.081493 0.109974"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="CMC_joint">
    <visual><origin xyz="0.00784 -0.001331 0.002706" rpy="0.159088 1.238485 0"/><geometry><cylinder radius="0.009029" length="0.0168"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J1" type="revolute">
    <parent link="base_link"/>
    <child link="CMC_joint"/>
    <origin xyz="0.028712 0.0085244 -0.020575" rpy="1.5708 0.89647 1.2039"/>
    <axis xyz="0 -0.090031 0.99594"/>
    <limit lower="-0.0448" upper="1.6508" effort="0.6" velocity="8.58701992"/>
  </joint>
  <link name="CMC_2rd">
    <visual><origin xyz="0.015352 -0.000979 -0.00627" rpy="-3.082611 1.183089 3.141593"/><geometry><cylinder radius="0.009029" length="0.033224"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J2" type="revolute">
    <parent link="CMC_joint"/>
    <child link="CMC_2rd"/>
    <origin xyz="0.0156801041480007 -0.00266138390252596 0.00541134550383846" rpy="0.00909459878463471 -0.660505072285366 -0.556810887711753"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.1659" upper="0.9339" effort="0.6" velocity="11.10029404"/>
  </joint>
  <link name="MCP_thumb">
    <visual><origin xyz="0.014497 -0.000278 0.000125" rpy="0.019198 1.562174 0"/><geometry><cylinder radius="0.009029" length="0.029001"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J3" type="revolute">
    <parent link="CMC_2rd"/>
    <child link="MCP_thumb"/>
    <origin xyz="0.0307049994928983 -0.00195849650384492 -0.0125392357745206" rpy="0.338193019740776 0.327653658937842 7.00736436970164E-05"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="IP_thumb">
    <visual><origin xyz="0.01465 -0.000525 -0.000125" rpy="-3.105773 1.562264 3.141593"/><geometry><cylinder radius="0.009029" length="0.02932"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.0293 -0.00105 -0.00025" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J4" type="revolute">
    <parent link="MCP_thumb"/>
    <child link="IP_thumb"/>
    <origin xyz="0.0289946553564472 -0.000556723643987275 0.000250000742295495" rpy="0 0 -0.0191986217719388"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_thumb"/>
  <joint name="thumb_fingertip_fixed" type="fixed">
    <parent link="IP_thumb"/>
    <child link="fingertip_thumb"/>
    <origin xyz="0.0292999997200636 -0.0010500018784308 -0.00025000011216555" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_index">
    <visual><origin xyz="0.002 0.0011 0" rpy="0 -1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_index"/>
    <origin xyz="0.091917 -0.0058701 -0.029434" rpy="0.21936 0.12347 -0.045393"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_index">
    <visual><origin xyz="0.018309 -0.0023 0.000008" rpy="0.124968 1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J2" type="revolute">
    <parent link="MCP_joint_index"/>
    <child link="PIPMCP_2rd_index"/>
    <origin xyz="0.00400000572579264 0.00220000016530783 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_index">
    <visual><origin xyz="0.0145 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J3" type="revolute">
    <parent link="PIPMCP_2rd_index"/>
    <child link="DIP_index"/>
    <origin xyz="0.0366176824738117 -0.00460000000550348 1.55808514895779E-05" rpy="0 -0.000433200557107903 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_index">
    <visual><origin xyz="0.01335 -0.000525 0" rpy="0 1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.0267 -0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J4" type="revolute">
    <parent link="DIP_index"/>
    <child link="tipmount_index"/>
    <origin xyz="0.0290000000150085 0 0" rpy="-0.000268594994179294 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_index"/>
  <joint name="index_fingertip_fixed" type="fixed">
    <parent link="tipmount_index"/>
    <child link="fingertip_index"/>
    <origin xyz="0.0267000002264318 -0.0010499955002608 0" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_middle">
    <visual><origin xyz="0.002 0.0011 0" rpy="0 -1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_middle"/>
    <origin xyz="0.089544 -0.01046 -0.0074615" rpy="-0.00058165 0 -0.087266"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_middle">
    <visual><origin xyz="0.018309 -0.0023 0.000008" rpy="0.124968 1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J2" type="revolute">
    <parent link="MCP_joint_middle"/>
    <child link="PIPMCP_2rd_middle"/>
    <origin xyz="0.00400000560823636 0.00220000049330733 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_middle">
    <visual><origin xyz="0.0145 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J3" type="revolute">
    <parent link="PIPMCP_2rd_middle"/>
    <child link="DIP_middle"/>
    <origin xyz="0.0366176824738017 -0.00460000000550421 1.55808781510235E-05" rpy="0 -0.000433201285194692 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_middle">
    <visual><origin xyz="0.01335 -0.000525 0" rpy="0 1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.0267 -0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J4" type="revolute">
    <parent link="DIP_middle"/>
    <child link="tipmount_middle"/>
    <origin xyz="0.0290000000150071 0 0" rpy="-0.000268594994177509 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_middle"/>
  <joint name="fingertip_middle_fixed" type="fixed">
    <parent link="tipmount_middle"/>
    <child link="fingertip_middle"/>
    <origin xyz="0.0267000010616325 -0.00104999547345504 0" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_ring">
    <visual><origin xyz="0.002 0.0011 0" rpy="0 -1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_ring"/>
    <origin xyz="0.084429 -0.0076649 0.013712" rpy="-0.047114 -0.094229 -0.0797"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_ring">
    <visual><origin xyz="0.018309 -0.0023 0.000008" rpy="0.124968 1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J2" type="revolute">
    <parent link="MCP_joint_ring"/>
    <child link="PIPMCP_2rd_ring"/>
    <origin xyz="0.00400000548151012 0.00220000053062528 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_ring">
    <visual><origin xyz="0.0145 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J3" type="revolute">
    <parent link="PIPMCP_2rd_ring"/>
    <child link="DIP_ring"/>
    <origin xyz="0.0366176824738012 -0.00460000000550289 1.55808781512482E-05" rpy="0 -0.000433201285206678 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_ring">
    <visual><origin xyz="0.01335 -0.000525 0" rpy="0 1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.0267 -0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J4" type="revolute">
    <parent link="DIP_ring"/>
    <child link="tipmount_ring"/>
    <origin xyz="0.0290000000150084 0 0" rpy="-0.000268594994175708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_ring"/>
  <joint name="fingertip_ring_fixed" type="fixed">
    <parent link="tipmount_ring"/>
    <child link="fingertip_ring"/>
    <origin xyz="0.0267000011448659 -0.00104999555515978 0" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_pinky">
    <visual><origin xyz="0.002 0.0011 0" rpy="0 -1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_pinky"/>
    <origin xyz="0.0742813381412301 -0.00226865106331043 0.0340011106650484" rpy="-0.160211605076604 -0.204706760831129 -0.0615785617133367"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_pinky">
    <visual><origin xyz="0.018309 -0.0023 0.000008" rpy="0.124968 1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J2" type="revolute">
    <parent link="MCP_joint_pinky"/>
    <child link="PIPMCP_2rd_pinky"/>
    <origin xyz="0.00400000528145911 0.00220000070138177 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_pinky">
    <visual><origin xyz="0.0145 0 0" rpy="0 1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J3" type="revolute">
    <parent link="PIPMCP_2rd_pinky"/>
    <child link="DIP_pinky"/>
    <origin xyz="0.0366176824738007 -0.00460000000550438 1.55808781513132E-05" rpy="0 -0.000433201285208329 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_pinky">
    <visual><origin xyz="0.01335 -0.000525 0" rpy="0 1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0.0267 -0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J4" type="revolute">
    <parent link="DIP_pinky"/>
    <child link="tipmount_pinky"/>
    <origin xyz="0.0290000000150084 0 0" rpy="-0.000268594994171511 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_pinky"/>
  <joint name="fingertip_pinky_fixed" type="fixed">
    <parent link="tipmount_pinky"/>
    <child link="fingertip_pinky"/>
    <origin xyz="0.02670000114824 -0.00104999555977793 0" rpy="0 0 0"/>
  </joint>
</robot>
