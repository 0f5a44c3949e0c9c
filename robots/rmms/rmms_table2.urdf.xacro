<?xml version="1.0"?>
<!-- The RMMS configuration of Paredis & Khosla (1996), Section 6, Table 2:
     a base, three pivot joint modules, one rotate joint module and a link
     module. Standard Denavit-Hartenberg parameters (see README.md here for
     why the link offsets d carry the opposite sign to the table as printed):

       joint   d [m]     a [m]    alpha [rad]   module
       1       0.1373    0.0      pi/2          pivot
       2      -0.7344    0.0      pi/2          rotate
       3       0.1373    0.3270  -pi/2          pivot
       4       0.1373    0.4705   0.0           pivot

     Link frame i (the body turned by joint i) sits at DH frame i-1 rotated by
     theta_i; in it, the link offset d runs along z and the link length a
     along x, and joint i+1 sits at (a, 0, d) turned by alpha about x. The tip
     frame is DH frame 4 (the same orientation). Joint limits: +-limit_deg.

     Arguments (a task file's [robot] args, e.g. for a design sweep): limit_deg,
     and the module lengths link2_offset (|d| of joint 2, 0.7344 m),
     link3_length (a of joint 3, 0.3270 m) and link4_length (a of joint 4 with
     the tool, 0.4705 m).
-->
<robot name="rmms_table2" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="rmms_modules.xacro"/>

  <xacro:arg name="limit_deg" default="165"/>
  <xacro:property name="limit_deg" value="$(arg limit_deg)"/>
  <xacro:property name="tool_length" value="0.15"/>
  <xacro:arg name="link2_offset" default="0.7344"/>
  <xacro:arg name="link3_length" default="0.3270"/>
  <xacro:arg name="link4_length" default="0.4705"/>
  <xacro:property name="link2_offset" value="$(arg link2_offset)"/>
  <xacro:property name="link3_length" value="$(arg link3_length)"/>
  <xacro:property name="link4_length" value="$(arg link4_length)"/>

  <!-- The tubes of one DH row inside the body `link`: the offset d along
       +-z, then the length a along x (Ry(pi/2) takes z onto x). -->
  <xacro:macro name="dh_tubes" params="prefix link d a">
    <xacro:if value="${d != 0}">
      <xacro:rmms_link name="${prefix}_offset" parent="${link}" length="${d if d &gt; 0 else -d}"
                       rpy="${pi if d &lt; 0 else 0} 0 0"/>
    </xacro:if>
    <xacro:if value="${a != 0}">
      <xacro:rmms_link name="${prefix}_length" parent="${link}" length="${a}"
                       xyz="0 0 ${d}" rpy="0 ${pi / 2} 0"/>
    </xacro:if>
  </xacro:macro>

  <xacro:rmms_base name="base"/>

  <xacro:rmms_pivot name="joint1" parent="base" child="link1" limit_deg="${limit_deg}"/>
  <xacro:dh_tubes prefix="link1" link="link1" d="0.1373" a="0.0"/>

  <xacro:rmms_rotate name="joint2" parent="link1" child="link2"
                     xyz="0 0 0.1373" rpy="${pi / 2} 0 0" limit_deg="${limit_deg}"/>
  <xacro:dh_tubes prefix="link2" link="link2" d="${-link2_offset}" a="0.0"/>

  <xacro:rmms_pivot name="joint3" parent="link2" child="link3"
                    xyz="0 0 ${-link2_offset}" rpy="${pi / 2} 0 0" limit_deg="${limit_deg}"/>
  <xacro:dh_tubes prefix="link3" link="link3" d="0.1373" a="${link3_length}"/>

  <xacro:rmms_pivot name="joint4" parent="link3" child="link4"
                    xyz="${link3_length} 0 0.1373" rpy="${-pi / 2} 0 0" limit_deg="${limit_deg}"/>
  <!-- Last row: the offset tube, then the link module and the tool share the
       length a = link4_length along x. -->
  <xacro:dh_tubes prefix="link4" link="link4" d="0.1373" a="${link4_length - tool_length}"/>
  <xacro:rmms_tool name="tool" parent="link4" length="${tool_length}" tip="tip"
                   xyz="${link4_length - tool_length} 0 0.1373" rpy="0 ${pi / 2} 0"
                   tip_rpy="0 ${-pi / 2} 0"/>
</robot>
