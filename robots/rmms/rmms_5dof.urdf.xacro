<?xml version="1.0"?>
<!-- A 5-joint RMMS assembly: the Table 2 arm with one more pivot module at the
     wrist (joint 5, its axis across link 4, 0.15 m before the tip). With an
     xyz task its redundancy is two. Joints 1-4 and their modules are those of
     rmms_table2.urdf.xacro; link 4's tube is shortened by the module and the
     tool rides on joint 5. -->
<robot name="rmms_5dof" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="rmms_modules.xacro"/>

  <xacro:arg name="limit_deg" default="165"/>
  <xacro:property name="limit_deg" value="$(arg limit_deg)"/>
  <xacro:property name="tool_length" value="0.15"/>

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
  <xacro:dh_tubes prefix="link2" link="link2" d="-0.7344" a="0.0"/>

  <xacro:rmms_pivot name="joint3" parent="link2" child="link3"
                    xyz="0 0 -0.7344" rpy="${pi / 2} 0 0" limit_deg="${limit_deg}"/>
  <xacro:dh_tubes prefix="link3" link="link3" d="0.1373" a="0.3270"/>

  <xacro:rmms_pivot name="joint4" parent="link3" child="link4"
                    xyz="0.3270 0 0.1373" rpy="${-pi / 2} 0 0" limit_deg="${limit_deg}"/>
  <!-- Last row: the offset tube and a shorter link module, then the extra
       pivot (axis along link 4's y), a short link and the tool. -->
  <xacro:dh_tubes prefix="link4" link="link4" d="0.1373" a="${0.4705 - 2 * tool_length}"/>
  <xacro:rmms_pivot name="joint5" parent="link4" child="link5"
                    xyz="${0.4705 - 2 * tool_length} 0 0.1373" rpy="${pi / 2} 0 0"
                    limit_deg="${limit_deg}"/>
  <xacro:rmms_tool name="tool" parent="link5" length="${2 * tool_length}" tip="tip"
                   rpy="0 ${pi / 2} 0"/>
</robot>
