<?xml version="1.0"?>
<!-- wuji_right: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Wuji/right/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="wuji_right">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="base_link">
    <visual><origin xyz="-0.045958 0.000968 -0.002284" rpy="1.570796 0 -1.570796"/><geometry><box size="0.037042 0.081492 0.109974"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="CMC_joint">
    <visual><origin xyz="-0.00728 0.001917 -0.002883" rpy="2.90151 -1.193754 3.141593"/><geometry><cylinder radius="0.009029" length="0.016122"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J1" type="revolute">
    <parent link="base_link"/>
    <child link="CMC_joint"/>
    <origin xyz="-0.0287119473549832 -0.00852444239874984 0.0205754013367985" rpy="1.6609493542778 0.89646815577158 1.20388201170241"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0448" upper="1.6508" effort="0.6" velocity="8.58701992"/>
  </joint>
  <link name="CMC_2rd">
    <visual><origin xyz="-0.015383 -0.000028 0.006293" rpy="0.001678 -1.18248 0"/><geometry><cylinder radius="0.009029" length="0.033241"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J2" type="revolute">
    <parent link="CMC_joint"/>
    <child link="CMC_2rd"/>
    <origin xyz="-0.0145598308576187 0.00383358648575016 -0.00576550871894678" rpy="-0.0914928971126661 -0.705739837158521 -0.493269803017064"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.1659" upper="0.9339" effort="0.6" velocity="11.10029404"/>
  </joint>
  <link name="MCP_thumb">
    <visual><origin xyz="-0.014497 0.000278 -0.000125" rpy="3.122395 -1.562174 3.141593"/><geometry><cylinder radius="0.009029" length="0.029001"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J3" type="revolute">
    <parent link="CMC_2rd"/>
    <child link="MCP_thumb"/>
    <origin xyz="-0.030766 -5.5784E-05 0.012586" rpy="0.33819 0.32765 7.0074E-05"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="IP_thumb">
    <visual><origin xyz="-0.01465 0.000525 0.000125" rpy="-0.03582 -1.562264 0"/><geometry><cylinder radius="0.009029" length="0.02932"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0293 0.00105 0.00025" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F1J4" type="revolute">
    <parent link="MCP_thumb"/>
    <child link="IP_thumb"/>
    <origin xyz="-0.0289946553564469 0.000556723643987157 -0.000250000742295356" rpy="0 0 -0.0191986217719369"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_thumb"/>
  <joint name="thumb_fingertip_fixed" type="fixed">
    <parent link="IP_thumb"/>
    <child link="fingertip_thumb"/>
    <origin xyz="-0.0293000002212205 0.00105000183074177 0.000250000081465665" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_index">
    <visual><origin xyz="-0.002 -0.0011 0" rpy="0 1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_index"/>
    <origin xyz="-0.0919165306699503 0.00587008921482919 0.0294338632809185" rpy="0.219360935022254 0.123470682741789 -0.0454105657545556"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_index">
    <visual><origin xyz="-0.018309 0.0023 0.000008" rpy="-0.124968 -1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J2" type="revolute">
    <parent link="MCP_joint_index"/>
    <child link="PIPMCP_2rd_index"/>
    <origin xyz="-0.00400000572579078 -0.00220000016539656 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_index">
    <visual><origin xyz="-0.0145 0 0" rpy="0 -1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J3" type="revolute">
    <parent link="PIPMCP_2rd_index"/>
    <child link="DIP_index"/>
    <origin xyz="-0.0366176824738114 0.00460000000550533 1.55808514892761E-05" rpy="0 0.000433200557103518 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_index">
    <visual><origin xyz="-0.01335 0.000525 0" rpy="0 -1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0267 0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F2J4" type="revolute">
    <parent link="DIP_index"/>
    <child link="tipmount_index"/>
    <origin xyz="-0.0290000000150093 0 0" rpy="0.000268594994177152 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_index"/>
  <joint name="index_fingertip_fixed" type="fixed">
    <parent link="tipmount_index"/>
    <child link="fingertip_index"/>
    <origin xyz="-0.0267000004409279 0.00104999554055549 0" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_middle">
    <visual><origin xyz="-0.002 -0.0011 0" rpy="0 1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_middle"/>
    <origin xyz="-0.0895435117703842 0.0104597238611381 0.00746146014384912" rpy="-0.000581649931470466 0 -0.0872664772858757"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_middle">
    <visual><origin xyz="-0.018309 0.0023 0.000008" rpy="-0.124968 -1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J2" type="revolute">
    <parent link="MCP_joint_middle"/>
    <child link="PIPMCP_2rd_middle"/>
    <origin xyz="-0.00400000560823693 -0.00220000049330705 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_middle">
    <visual><origin xyz="-0.0145 0 0" rpy="0 -1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J3" type="revolute">
    <parent link="PIPMCP_2rd_middle"/>
    <child link="DIP_middle"/>
    <origin xyz="-0.0366176824738062 0.00460000000550358 1.55808609508257E-05" rpy="0 0.000433200815469852 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_middle">
    <visual><origin xyz="-0.01335 0.000525 0" rpy="0 -1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0267 0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F3J4" type="revolute">
    <parent link="DIP_middle"/>
    <child link="tipmount_middle"/>
    <origin xyz="-0.02900000001501 0 0" rpy="0.000268594994184729 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_middle"/>
  <joint name="fingertip_middle_fixed" type="fixed">
    <parent link="tipmount_middle"/>
    <child link="fingertip_middle"/>
    <origin xyz="-0.0267000004204019 0.00104999549760285 0" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_ring">
    <visual><origin xyz="-0.002 -0.0011 0" rpy="0 1.570796 -2.638749"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_ring"/>
    <origin xyz="-0.084429 0.0076649 -0.013712" rpy="-0.047172 -0.094201 -0.079087"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_ring">
    <visual><origin xyz="-0.018309 0.0023 0.000008" rpy="-0.124967 -1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036906"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J2" type="revolute">
    <parent link="MCP_joint_ring"/>
    <child link="PIPMCP_2rd_ring"/>
    <origin xyz="-0.004 -0.0022 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_ring">
    <visual><origin xyz="-0.0145 0 0" rpy="0 -1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J3" type="revolute">
    <parent link="PIPMCP_2rd_ring"/>
    <child link="DIP_ring"/>
    <origin xyz="-0.036618 0.0046 1.5581E-05" rpy="0 0.0004332 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_ring">
    <visual><origin xyz="-0.01335 0.00052 0" rpy="0 -1.570796 -0.038947"/><geometry><cylinder radius="0.009029" length="0.02672"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0267 0.00104 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F4J4" type="revolute">
    <parent link="DIP_ring"/>
    <child link="tipmount_ring"/>
    <origin xyz="-0.029 0 0" rpy="0.00026859 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_ring"/>
  <joint name="fingertip_ring_fixed" type="fixed">
    <parent link="tipmount_ring"/>
    <child link="fingertip_ring"/>
    <origin xyz="-0.0267 0.0010404 0" rpy="0 0 0"/>
  </joint>
  <link name="MCP_joint_pinky">
    <visual><origin xyz="-0.002 -0.0011 0" rpy="0 1.570796 -2.63875"/><geometry><cylinder radius="0.009029" length="0.004565"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J1" type="revolute">
    <parent link="base_link"/>
    <child link="MCP_joint_pinky"/>
    <origin xyz="-0.0742813381427243 0.00226865106058523 -0.0340011106648663" rpy="-0.160365374712629 -0.204586980120563 -0.0608219010949235"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.63595" upper="0.0" effort="1.0" velocity="8.203047484"/>
  </joint>
  <link name="PIPMCP_2rd_pinky">
    <visual><origin xyz="-0.018309 0.0023 0.000008" rpy="-0.124968 -1.570371 0"/><geometry><cylinder radius="0.009029" length="0.036905"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J2" type="revolute">
    <parent link="MCP_joint_pinky"/>
    <child link="PIPMCP_2rd_pinky"/>
    <origin xyz="-0.0040000052819367 -0.00220000069793736 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.495" upper="0.495" effort="0.2" velocity="8.115781022"/>
  </joint>
  <link name="DIP_pinky">
    <visual><origin xyz="-0.0145 0 0" rpy="0 -1.570796 0"/><geometry><cylinder radius="0.009029" length="0.029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J3" type="revolute">
    <parent link="PIPMCP_2rd_pinky"/>
    <child link="DIP_pinky"/>
    <origin xyz="-0.0366176824738007 0.00460000000550368 1.55808781511432E-05" rpy="0 0.00043320128520894 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="12.86307659"/>
  </joint>
  <link name="tipmount_pinky">
    <visual><origin xyz="-0.01335 0.000525 0" rpy="0 -1.570796 -0.039305"/><geometry><cylinder radius="0.009029" length="0.026721"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="-0.0267 0.00105 0" rpy="0 0 0"/><geometry><sphere radius="0.009029"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="F5J4" type="revolute">
    <parent link="DIP_pinky"/>
    <child link="tipmount_pinky"/>
    <origin xyz="-0.0290000000150085 0 0" rpy="0.000268594994171455 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="1.6272" effort="0.3" velocity="13.57866158"/>
  </joint>
  <link name="fingertip_pinky"/>
  <joint name="fingertip_pinky_fixed" type="fixed">
    <parent link="tipmount_pinky"/>
    <child link="fingertip_pinky"/>
    <origin xyz="-0.0267000010157146 0.00104999545263939 0" rpy="0 0 0"/>
  </joint>
</robot>
