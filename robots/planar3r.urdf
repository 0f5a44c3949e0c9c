<?xml version="1.0"?>
<!-- Planar 3R arm of Paredis & Khosla (1996), Section 5.
     Three revolute joints about z, unit links, tip frame at the end of link 3.
     Limits +-100, +-150, +-150 deg. Collision geometry: each link is a capsule
     of radius 0.01 m, written as a cylinder and two end spheres (their union is
     exactly the capsule, and every URDF parser reads them). 
     velocity="0": no velocity limit (the paper gives none; urdfdom needs the
     attribute, and ftp reads 0 as none). -->
<robot name="planar3r">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.083"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="link1_shaft"><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.01" length="1.0"/></geometry></collision>
    <collision name="link1_cap0"><origin xyz="0 0 0"/><geometry><sphere radius="0.01"/></geometry></collision>
    <collision name="link1_cap1"><origin xyz="1 0 0"/><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.083"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="link2_shaft"><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.01" length="1.0"/></geometry></collision>
    <collision name="link2_cap0"><origin xyz="0 0 0"/><geometry><sphere radius="0.01"/></geometry></collision>
    <collision name="link2_cap1"><origin xyz="1 0 0"/><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.083"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="link3_shaft"><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.01" length="1.0"/></geometry></collision>
    <collision name="link3_cap0"><origin xyz="0 0 0"/><geometry><sphere radius="0.01"/></geometry></collision>
    <collision name="link3_cap1"><origin xyz="1 0 0"/><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="10" velocity="0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="10" velocity="0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="10" velocity="0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link3"/><child link="tip"/>
    <origin xyz="1 0 0"/>
  </joint>
</robot>
