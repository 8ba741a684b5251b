<?xml version="1.0"?>
<!-- shadow_right: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and
     joint names, origins, axes, limits, mimic) carried over unchanged from unidex-ai/UniDex@97d869e
     HandAdapter/urdf/base/Shadow/right/main.urdf; the reference root link and its fixed joint are dropped (the
     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.
     Generated file: edit the generator, not this file. -->
<robot name="shadow_right">
  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>
  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>
  <link name="forearm">
    <visual><origin xyz="0 -0.005 0.106505" rpy="0 0.046912 -1.570796"/><geometry><cylinder radius="0.014311" length="0.213245"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <link name="wrist">
    <visual><origin xyz="0 0 0.017" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.014311" length="0.034"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <joint name="WRJ2" type="fixed">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0 -0.010 0.21301" rpy="0 0 0"/>
  </joint>
  <link name="palm">
    <visual><origin xyz="0.000501 -0.000461 0.0495" rpy="0 0 -1.57097"/><geometry><box size="0.034116 0.08489 0.116889"/></geometry><material name="unidex_palm"/></visual>
  </link>
  <joint name="ee_fixed_joint" type="fixed">
    <parent link="palm"/>
    <child link="ee_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 -1.57079"/>
  </joint>
  <link name="ee_link"/>
  <joint name="WRJ1" type="fixed">
    <parent link="wrist"/>
    <child link="palm"/>
    <origin xyz="0 0 0.034" rpy="0 0 0"/>
  </joint>
  <link name="imu"/>
  <joint name="palm_to_imu" type="fixed">
    <parent link="palm"/>
    <child link="imu"/>
    <origin xyz="0.01785 0.00765 0.049125" rpy="-1.5707963 3.141592 0.0"/>
  </joint>
  <link name="ffknuckle">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.009839"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="FFJ4" type="revolute">
    <parent link="palm"/>
    <child link="ffknuckle"/>
    <origin xyz="0.033 0 0.095" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.349065850399" upper="0.349065850399" effort="2" velocity="2.0"/>
  </joint>
  <link name="ffproximal">
    <visual><origin xyz="0 0 0.0225" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.045"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="FFJ3" type="revolute">
    <parent link="ffknuckle"/>
    <child link="ffproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.261799387799" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="ffmiddle">
    <visual><origin xyz="0 0 0.0125" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.025"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="FFJ2" type="revolute">
    <parent link="ffproximal"/>
    <child link="ffmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="ffdistal">
    <visual><origin xyz="0 0 0.013" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.026"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.026" rpy="0 0 0"/><geometry><sphere radius="0.008944"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="FFJ1" type="revolute">
    <parent link="ffmiddle"/>
    <child link="ffdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="fftip"/>
  <joint name="FFtip" type="fixed">
    <parent link="ffdistal"/>
    <child link="fftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <link name="mfknuckle">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.009839"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="MFJ4" type="revolute">
    <parent link="palm"/>
    <child link="mfknuckle"/>
    <origin xyz="0.011 0 0.099" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.349065850399" upper="0.349065850399" effort="2" velocity="2.0"/>
  </joint>
  <link name="mfproximal">
    <visual><origin xyz="0 0 0.0225" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.045"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="MFJ3" type="revolute">
    <parent link="mfknuckle"/>
    <child link="mfproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.261799387799" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="mfmiddle">
    <visual><origin xyz="0 0 0.0125" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.025"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="MFJ2" type="revolute">
    <parent link="mfproximal"/>
    <child link="mfmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="mfdistal">
    <visual><origin xyz="0 0 0.013" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.026"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.026" rpy="0 0 0"/><geometry><sphere radius="0.008944"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="MFJ1" type="revolute">
    <parent link="mfmiddle"/>
    <child link="mfdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="mftip"/>
  <joint name="MFtip" type="fixed">
    <parent link="mfdistal"/>
    <child link="mftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <link name="rfknuckle">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.009839"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="RFJ4" type="revolute">
    <parent link="palm"/>
    <child link="rfknuckle"/>
    <origin xyz="-0.011 0 0.095" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349065850399" upper="0.349065850399" effort="2" velocity="2.0"/>
  </joint>
  <link name="rfproximal">
    <visual><origin xyz="0 0 0.0225" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.045"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="RFJ3" type="revolute">
    <parent link="rfknuckle"/>
    <child link="rfproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.261799387799" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="rfmiddle">
    <visual><origin xyz="0 0 0.0125" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.025"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="RFJ2" type="revolute">
    <parent link="rfproximal"/>
    <child link="rfmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="rfdistal">
    <visual><origin xyz="0 0 0.013" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.026"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.026" rpy="0 0 0"/><geometry><sphere radius="0.008944"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="RFJ1" type="revolute">
    <parent link="rfmiddle"/>
    <child link="rfdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="rftip"/>
  <joint name="RFtip" type="fixed">
    <parent link="rfdistal"/>
    <child link="rftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <link name="lfmetacarpal">
    <visual><origin xyz="0.026986 0 0.018897" rpy="-0.9599 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.06589"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="LFJ5" type="revolute">
    <parent link="palm"/>
    <child link="lfmetacarpal"/>
    <origin xyz="-0.033 0 0.02071" rpy="0 -0.9599 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.785398163397" effort="2" velocity="2.0"/>
  </joint>
  <link name="lfknuckle">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.009839"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="LFJ4" type="revolute">
    <parent link="lfmetacarpal"/>
    <child link="lfknuckle"/>
    <origin xyz="0.05397275 0 0.03779463" rpy="0 0.9599 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.349065850399" upper="0.349065850399" effort="2" velocity="2.0"/>
  </joint>
  <link name="lfproximal">
    <visual><origin xyz="0 0 0.0225" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.045"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="LFJ3" type="revolute">
    <parent link="lfknuckle"/>
    <child link="lfproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.261799387799" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="lfmiddle">
    <visual><origin xyz="0 0 0.0125" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.025"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="LFJ2" type="revolute">
    <parent link="lfproximal"/>
    <child link="lfmiddle"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="lfdistal">
    <visual><origin xyz="0 0 0.013" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.026"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.026" rpy="0 0 0"/><geometry><sphere radius="0.008944"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="LFJ1" type="revolute">
    <parent link="lfmiddle"/>
    <child link="lfdistal"/>
    <origin xyz="0 0 0.025" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.57079632679" effort="2" velocity="2.0"/>
  </joint>
  <link name="lftip"/>
  <joint name="LFtip" type="fixed">
    <parent link="lfdistal"/>
    <child link="lftip"/>
    <origin xyz="0 0 0.026" rpy="0 0 0"/>
  </joint>
  <link name="thbase">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.009839"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="THJ5" type="revolute">
    <parent link="palm"/>
    <child link="thbase"/>
    <origin xyz="0.034 -0.00858 0.029" rpy="-0.785398163397 0 -1.57079632679"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.0471975512" upper="1.0471975512" effort="5.0" velocity="4.0"/>
  </joint>
  <link name="thproximal">
    <visual><origin xyz="0 0 0.019" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.038"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="THJ4" type="revolute">
    <parent link="thbase"/>
    <child link="thproximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="1.2217304764" effort="3" velocity="4.0"/>
  </joint>
  <link name="thhub">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.009839"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="THJ3" type="revolute">
    <parent link="thproximal"/>
    <child link="thhub"/>
    <origin xyz="0 0 0.038" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.209439510239" upper="0.209439510239" effort="2.0" velocity="4.0"/>
  </joint>
  <link name="thmiddle">
    <visual><origin xyz="0 0 0.016" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.032"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="THJ2" type="revolute">
    <parent link="thhub"/>
    <child link="thmiddle"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.698131700798" upper="0.698131700798" effort="2.0" velocity="2.0"/>
  </joint>
  <link name="thdistal">
    <visual><origin xyz="0 0 0.01375" rpy="0 0 -1.570796"/><geometry><cylinder radius="0.008944" length="0.0275"/></geometry><material name="unidex_finger"/></visual>
    <visual><origin xyz="0 0 0.0275" rpy="0 0 0"/><geometry><sphere radius="0.008944"/></geometry><material name="unidex_finger"/></visual>
  </link>
  <joint name="THJ1" type="revolute">
    <parent link="thmiddle"/>
    <child link="thdistal"/>
    <origin xyz="0 0 0.032" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.261799387799" upper="1.57079632679" effort="1.0" velocity="4.0"/>
  </joint>
  <link name="thtip"/>
  <joint name="THtip" type="fixed">
    <parent link="thdistal"/>
    <child link="thtip"/>
    <origin xyz="0 0 0.0275" rpy="0 0 0"/>
  </joint>
</robot>
