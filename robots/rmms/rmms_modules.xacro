<?xml version="1.0"?>
<!-- Modules of the Reconfigurable Modular Manipulator System (RMMS, CMU).

     Each macro writes one module: its links, its joint (if any), and its
     visual and collision geometry. Collision shapes are cylinders; a link
     tube is a capsule written as a cylinder plus two end spheres (URDF has no
     capsule and neither urdfdom nor yourdfpy reads one).

     Frames: a joint module's joint turns about its own z axis; a link or tool
     module's tube runs along its own +z axis from its mount. Sizes [m] are
     those of the RMMS hardware to within a centimetre: joint housings about
     0.12 m across, link tubes 0.08 m across.
-->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <xacro:property name="rmms_default_limit_deg" value="165"/>

  <!-- A capsule along +z from z = 0 to z = length, in the enclosing link. -->
  <xacro:macro name="rmms_capsule" params="radius length">
    <visual>
      <origin xyz="0 0 ${length / 2}"/>
      <geometry><cylinder radius="${radius}" length="${length}"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 ${length / 2}"/>
      <geometry><cylinder radius="${radius}" length="${length}"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="${radius}"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 ${length}"/>
      <geometry><sphere radius="${radius}"/></geometry>
    </collision>
  </xacro:macro>

  <xacro:macro name="rmms_inertial" params="mass">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="${mass}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </xacro:macro>

  <!-- The base: a drum of radius 0.1 m under the first joint (z < 0). -->
  <xacro:macro name="rmms_base" params="name">
    <link name="${name}">
      <xacro:rmms_inertial mass="5.0"/>
      <visual>
        <origin xyz="0 0 -0.06"/>
        <geometry><cylinder radius="0.1" length="0.12"/></geometry>
      </visual>
      <collision>
        <origin xyz="0 0 -0.06"/>
        <geometry><cylinder radius="0.1" length="0.12"/></geometry>
      </collision>
    </link>
  </xacro:macro>

  <!-- A revolute joint module (shared by the pivot and rotate modules):
       the joint at xyz/rpy in the parent, turning about z, and the child link
       carrying the housing, a cylinder along the joint axis. -->
  <xacro:macro name="rmms_joint_module"
               params="name parent child xyz rpy limit_deg housing_radius housing_length">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
      <axis xyz="0 0 1"/>
      <!-- velocity="0": no velocity limit (the paper gives none; urdfdom needs the
           attribute); a task sets one with [limits] velocity_deg_s -->
      <limit lower="${-limit_deg * pi / 180}" upper="${limit_deg * pi / 180}"
             effort="60" velocity="0"/>
    </joint>
    <link name="${child}">
      <xacro:rmms_inertial mass="2.0"/>
      <visual>
        <origin xyz="0 0 0"/>
        <geometry><cylinder radius="${housing_radius}" length="${housing_length}"/></geometry>
      </visual>
      <collision>
        <origin xyz="0 0 0"/>
        <geometry><cylinder radius="${housing_radius}" length="${housing_length}"/></geometry>
      </collision>
    </link>
  </xacro:macro>

  <!-- Pivot joint module: the links leave the housing sideways, so the
       housing is a wide knuckle across the joint axis. -->
  <xacro:macro name="rmms_pivot"
               params="name parent child xyz:='0 0 0' rpy:='0 0 0' limit_deg:=${rmms_default_limit_deg}">
    <xacro:rmms_joint_module name="${name}" parent="${parent}" child="${child}"
                             xyz="${xyz}" rpy="${rpy}" limit_deg="${limit_deg}"
                             housing_radius="0.06" housing_length="0.14"/>
  </xacro:macro>

  <!-- Rotate joint module: input and output on the joint axis, so the housing
       is a short drum coaxial with it. -->
  <xacro:macro name="rmms_rotate"
               params="name parent child xyz:='0 0 0' rpy:='0 0 0' limit_deg:=${rmms_default_limit_deg}">
    <xacro:rmms_joint_module name="${name}" parent="${parent}" child="${child}"
                             xyz="${xyz}" rpy="${rpy}" limit_deg="${limit_deg}"
                             housing_radius="0.055" housing_length="0.10"/>
  </xacro:macro>

  <!-- Link module: a rigid tube of the given length along its +z axis,
       mounted at xyz/rpy in the parent. -->
  <xacro:macro name="rmms_link"
               params="name parent length xyz:='0 0 0' rpy:='0 0 0' radius:=0.04">
    <joint name="${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
    </joint>
    <link name="${name}">
      <xacro:rmms_inertial mass="1.0"/>
      <xacro:rmms_capsule radius="${radius}" length="${length}"/>
    </link>
  </xacro:macro>

  <!-- Tool: a thin stylus of the given length along +z, the tip frame at its
       end. Its collision capsule stops `clearance` short of the tip, so the
       tip itself may touch a surface (a table) that the arm must not enter. -->
  <xacro:macro name="rmms_tool"
               params="name parent length tip xyz:='0 0 0' rpy:='0 0 0' tip_rpy:='0 0 0'
                       radius:=0.012 clearance:=0.02">
    <joint name="${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
    </joint>
    <link name="${name}">
      <xacro:rmms_inertial mass="0.2"/>
      <xacro:rmms_capsule radius="${radius}" length="${length - clearance - radius}"/>
    </link>
    <joint name="${tip}_joint" type="fixed">
      <parent link="${name}"/>
      <child link="${tip}"/>
      <origin xyz="0 0 ${length}" rpy="${tip_rpy}"/>
    </joint>
    <link name="${tip}"/>
  </xacro:macro>

</robot>
