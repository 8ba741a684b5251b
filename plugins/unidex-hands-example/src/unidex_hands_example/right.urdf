<?xml version="1.0"?>
<robot name="example_right">
  <link name="palm"><visual><origin xyz="0 0 0.04"/><geometry><box size="0.02 0.07 0.08"/></geometry></visual></link>
  <link name="thumb_base"><visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.008" length="0.03"/></geometry></visual></link>
  <joint name="thumb_rot" type="revolute"><parent link="palm"/><child link="thumb_base"/><origin xyz="0.01 -0.03 0.02" rpy="0 0.6 0"/><axis xyz="0 0 1"/><limit lower="-0.2" upper="1.2" effort="1" velocity="1"/></joint>
  <link name="thumb_distal"><visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.008" length="0.03"/></geometry></visual></link>
  <joint name="thumb_flex" type="revolute"><parent link="thumb_base"/><child link="thumb_distal"/><origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="0" upper="1.3" effort="1" velocity="1"/></joint>
  <link name="thumb_tip"/>
  <joint name="thumb_tip_joint" type="fixed"><parent link="thumb_distal"/><child link="thumb_tip"/><origin xyz="0 0 0.03"/></joint>
  <link name="index_proximal"><visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.008" length="0.04"/></geometry></visual></link>
  <joint name="index_mcp" type="revolute"><parent link="palm"/><child link="index_proximal"/><origin xyz="0 0.0 0.08"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="index_distal"><visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.008" length="0.03"/></geometry></visual></link>
  <joint name="index_pip" type="revolute"><parent link="index_proximal"/><child link="index_distal"/><origin xyz="0 0 0.04"/><axis xyz="0 1 0"/><limit lower="0" upper="1.6" effort="1" velocity="1"/><mimic joint="index_mcp" multiplier="1.05" offset="0.02"/></joint>
  <link name="index_tip"/>
  <joint name="index_tip_joint" type="fixed"><parent link="index_distal"/><child link="index_tip"/><origin xyz="0 0 0.03"/></joint>
  <link name="middle_proximal"><visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.008" length="0.04"/></geometry></visual></link>
  <joint name="middle_mcp" type="revolute"><parent link="palm"/><child link="middle_proximal"/><origin xyz="0 0.022 0.08"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="middle_distal"><visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.008" length="0.03"/></geometry></visual></link>
  <joint name="middle_pip" type="revolute"><parent link="middle_proximal"/><child link="middle_distal"/><origin xyz="0 0 0.04"/><axis xyz="0 1 0"/><limit lower="0" upper="1.6" effort="1" velocity="1"/></joint>
  <link name="middle_tip"/>
  <joint name="middle_tip_joint" type="fixed"><parent link="middle_distal"/><child link="middle_tip"/><origin xyz="0 0 0.03"/></joint>
</robot>
