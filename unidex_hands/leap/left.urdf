<?xml version="1.0"?>
<!-- leap_left: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Leap/left/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="leap_left">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="palm_lower">
    <visual><origin xyz="-0.05 0.048029 -0.010811" rpy="0 1.570796 0"/><geometry><box size="0.047622 0.122058 0.126"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="wrist_link"/>
  <joint name="palm_lower_to_dummy" type="fixed">
    <parent link="palm_lower"/>
    <child link="wrist_link"/>
    <origin xyz="-0.1 0.03 -0.01" rpy="0 0 0"/>
  </joint>
  <link name="mcp_joint_1">
    <visual><origin xyz="-0.0061 0.01905 0.00725" rpy="0.290787 -1.207145 -1.570796"/><geometry><cylinder radius="0.013" length="0.042552"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="pip_1">
    <visual><origin xyz="0.0075 0.00715 -0.0065" rpy="2.481558 -0.832981 1.570796"/><geometry><cylinder radius="0.013" length="0.024464"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="dip_1">
    <visual><origin xyz="0 -0.01805 0.0001" rpy="0 1.565256 -1.570796"/><geometry><cylinder radius="0.013" length="0.036101"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="fingertip_1">
    <visual><origin xyz="0 -0.0275 0.0075" rpy="0 1.304544 -1.570796"/><geometry><cylinder radius="0.013" length="0.057009"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 -0.055 0.015" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="8" type="revolute">
    <parent link="mcp_joint_1"/>
    <child link="pip_1"/>
    <origin xyz="-0.012200000000000007713 0.038099999999999994982 0.014500000000000000736" rpy="-1.570796326794896558 -1.0065212660796336576e-15 1.5707963267948943376"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="9" type="revolute">
    <parent link="palm_lower"/>
    <child link="mcp_joint_1"/>
    <origin xyz="-0.0070952496528625457958 0.096057756134899472233 -0.01872240357846021927" rpy="1.5707963267948950037 1.5707963267948945596 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.314" upper="2.23" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="10" type="revolute">
    <parent link="pip_1"/>
    <child link="dip_1"/>
    <origin xyz="0.01499999999999996822 0.014299999999999904801 -0.012999999999999824196" rpy="1.5707963267948958919 -1.570796326794896336 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.506" upper="1.885" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="11" type="revolute">
    <parent link="dip_1"/>
    <child link="fingertip_1"/>
    <origin xyz="-4.0880582495572692636e-09 -0.036100004210367367397 0.00020000000000007858714" rpy="4.5935029425113685044e-17 -2.8730071914463794583e-16 4.4395481053923607589e-32"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.366" upper="2.042" effort="0.95" velocity="8.48"/>
  </joint>
  <link name="mcp_joint_2">
    <visual><origin xyz="-0.0061 0.01905 0.00725" rpy="0.290787 -1.207145 -1.570796"/><geometry><cylinder radius="0.013" length="0.042552"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="pip_2">
    <visual><origin xyz="0.0075 0.00715 -0.0065" rpy="2.481558 -0.832981 1.570796"/><geometry><cylinder radius="0.013" length="0.024464"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="dip_2">
    <visual><origin xyz="0 -0.01805 0.0001" rpy="0 1.565256 -1.570796"/><geometry><cylinder radius="0.013" length="0.036101"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="fingertip_2">
    <visual><origin xyz="0 -0.0275 0.0075" rpy="0 1.304544 -1.570796"/><geometry><cylinder radius="0.013" length="0.057009"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 -0.055 0.015" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="4" type="revolute">
    <parent link="mcp_joint_2"/>
    <child link="pip_2"/>
    <origin xyz="-0.012200000000000019856 0.038099999999999981104 0.01450000000000000594" rpy="-1.570796326794896558 -1.0065212760057939085e-15 1.5707963267948943376"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="5" type="revolute">
    <parent link="palm_lower"/>
    <child link="mcp_joint_2"/>
    <origin xyz="-0.0070952496528625388569 0.05060775613 -0.018722403578460229678" rpy="1.570796326794896558 1.570796326794896558 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.314" upper="2.23" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="6" type="revolute">
    <parent link="pip_2"/>
    <child link="dip_2"/>
    <origin xyz="0.014999999999999975159 0.014300000000000000211 -0.013000000000000018485" rpy="1.5707963267948958919 -1.570796326794896336 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.506" upper="1.885" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="7" type="revolute">
    <parent link="dip_2"/>
    <child link="fingertip_2"/>
    <origin xyz="1.0061396160665481148e-16 -0.036099999999999854428 0.00020000000000007858714" rpy="4.5935029425113654229e-17 -2.8730071914463794583e-16 1.4408183216511868558e-31"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.366" upper="2.042" effort="0.95" velocity="8.48"/>
  </joint>
  <link name="mcp_joint_3">
    <visual><origin xyz="-0.0061 0.01905 0.00725" rpy="0.290787 -1.207145 -1.570796"/><geometry><cylinder radius="0.013" length="0.042552"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="pip_3">
    <visual><origin xyz="0.0075 0.00715 -0.0065" rpy="2.481558 -0.832981 1.570796"/><geometry><cylinder radius="0.013" length="0.024464"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="dip_3">
    <visual><origin xyz="0 -0.01805 0.0001" rpy="0 1.565256 -1.570796"/><geometry><cylinder radius="0.013" length="0.036101"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="fingertip_3">
    <visual><origin xyz="0 -0.0275 0.0075" rpy="0 1.304544 -1.570796"/><geometry><cylinder radius="0.013" length="0.057009"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 -0.055 0.015" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="0" type="revolute">
    <parent link="mcp_joint_3"/>
    <child link="pip_3"/>
    <origin xyz="-0.012200000000000004244 0.038100000000000001921 0.014499999999999999001" rpy="-1.570796326794896558 -1.0065212660796360242e-15 1.5707963267948943376"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.047" upper="1.047" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="1" type="revolute">
    <parent link="palm_lower"/>
    <child link="mcp_joint_3"/>
    <origin xyz="-0.0070952454426398371343 0.00515775613 -0.018722407666402932774" rpy="1.5707963267948950037 1.5707963267948945596 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.314" upper="2.23" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="2" type="revolute">
    <parent link="pip_3"/>
    <child link="dip_3"/>
    <origin xyz="0.014999999999999971689 0.014299999999999951639 -0.012999999999999959505" rpy="1.5707963267948958919 -1.570796326794896336 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.506" upper="1.885" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="3" type="revolute">
    <parent link="dip_3"/>
    <child link="fingertip_3"/>
    <origin xyz="9.7144514654701197287e-17 -0.036099999999999868305 0.00020000000000007511769" rpy="4.5935029425113685044e-17 -2.8730071914463799514e-16 1.5565411607615035382e-32"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.366" upper="2.042" effort="0.95" velocity="8.48"/>
  </joint>
  <link name="mcp_joint_4">
    <visual><origin xyz="0 0.00715 -0.0065" rpy="-3.141593 -0.832981 1.570796"/><geometry><cylinder radius="0.013" length="0.019326"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="pip_4">
    <visual><origin xyz="0 0.00725 -0.0085" rpy="3.141593 -0.706199 1.570796"/><geometry><cylinder radius="0.013" length="0.022344"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="dip_4">
    <visual><origin xyz="0 0.0233 0.0001" rpy="0 -1.566505 -1.570796"/><geometry><cylinder radius="0.013" length="0.0466"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <link name="fingertip_4">
    <visual><origin xyz="0 -0.035 -0.0075" rpy="3.141593 1.359703 1.570796"/><geometry><cylinder radius="0.013" length="0.071589"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 -0.07 -0.015" rpy="0 0 0"/><geometry><sphere radius="0.013"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="12" type="revolute">
    <parent link="palm_lower"/>
    <child link="mcp_joint_4"/>
    <origin xyz="-0.069395249652862533996 0.002 -0.021622403578460215601" rpy="-1.571 0.0 -1.571"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.349" upper="2.094" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="13" type="revolute">
    <parent link="mcp_joint_4"/>
    <child link="pip_4"/>
    <origin xyz="-2.7755575615628913511e-17 0.014300000000000005415 -0.013000000000000011546" rpy="1.5707963267948958919 -1.570796326794896336 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="2.443" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="14" type="revolute">
    <parent link="pip_4"/>
    <child link="dip_4"/>
    <origin xyz="0 0.014499999999999966041 -0.017000000000000053263" rpy="-1.570796326794896558 1.6050198443300131245e-46 -1.9721522630516624601e-31"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.20" upper="1.90" effort="0.95" velocity="8.48"/>
  </joint>
  <joint name="15" type="revolute">
    <parent link="dip_4"/>
    <child link="fingertip_4"/>
    <origin xyz="-1.249000902703301108e-16 0.046599999999999863753 0.00019999999999997710581" rpy="1.5063958491491781023e-44 5.4234187233935260503e-31 3.141592653589793116"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.34" upper="1.88" effort="0.95" velocity="8.48"/>
  </joint>
  <link name="realtip_4"/>
  <joint name="16" type="fixed">
    <parent link="fingertip_1"/>
    <child link="realtip_4"/>
    <origin xyz="-0.0 -0.055 0.015" rpy="4.5935029425113685044e-17 -2.8730071914463794583e-16 4.4395481053923607589e-32"/>
  </joint>
  <link name="realtip_3"/>
  <joint name="17" type="fixed">
    <parent link="fingertip_2"/>
    <child link="realtip_3"/>
    <origin xyz="-0.0 -0.055 0.015" rpy="4.5935029425113685044e-17 -2.8730071914463794583e-16 4.4395481053923607589e-32"/>
  </joint>
  <link name="realtip_2"/>
  <joint name="18" type="fixed">
    <parent link="fingertip_3"/>
    <child link="realtip_2"/>
    <origin xyz="-0.0 -0.055 0.015" rpy="4.5935029425113685044e-17 -2.8730071914463794583e-16 4.4395481053923607589e-32"/>
  </joint>
  <link name="realtip"/>
  <joint name="19" type="fixed">
    <parent link="fingertip_4"/>
    <child link="realtip"/>
    <origin xyz="-0.0 -0.07 -0.015" rpy="4.5935029425113685044e-17 -2.8730071914463794583e-16 4.4395481053923607589e-32"/>
  </joint>
</robot>
