<?xml version="1.0"?>
<!-- KUKA LBR iiwa 7 R800, flange at tool0: tandem's derived collision model
     (kinematics/iiwa7-mesh.toml).
     Kinematics: the iiwa 7's published link lengths (0.34, 0.40, 0.40, 0.126 m) with the
     joint axes z, -y, z, y, z, -y, z, so that its joint angles are those of tandem's DH
     file kinematics/iiwa7.toml (ROS-Industrial's iiwa URDFs turn q2, q4 and q6 the other
     way); limits +-170/120/175 deg, velocity limits 98, 98, 100, 130, 140, 180, 180 deg/s.
     Collision: the iiwa 14 R820's collision meshes from ROS-Industrial's
     kuka_lbr_iiwa_support (Apache-2.0, in rtb-data/), link_1 and link_3 scaled along
     their z axes by 0.34/0.36 and 0.40/0.42 so that their joint housings sit on the
     shorter arm's axes. No public registry package carries the iiwa 7's own meshes: this
     is an approximation of its geometry (its housings' radii are the iiwa 14's), not
     KUKA's model of it. -->
<robot name="iiwa7_r800_derived">
  <link name="base_link">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/base_link.stl"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_1.stl" scale="1 1 0.94444444444444453"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_2.stl"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_3.stl" scale="1 1 0.95238095238095244"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_4.stl"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_5.stl"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_6.stl"/></geometry>
    </collision>
  </link>
  <link name="link_7">
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="rtb-data/kuka_lbr_iiwa_support/meshes/lbr_iiwa_14_r820/collision/link_7.stl"/></geometry>
    </collision>
  </link>
  <link name="tool0"/>
  <joint name="joint_a1" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.7104226669544429"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0.34"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 -1 0"/>
    <limit effort="0" lower="-2.0943951023931953" upper="2.0943951023931953" velocity="1.7104226669544429"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.7453292519943295"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0.4"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.0943951023931953" upper="2.0943951023931953" velocity="2.2689280275926285"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-2.9670597283903604" upper="2.9670597283903604" velocity="2.4434609527920612"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0.4"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="0 -1 0"/>
    <limit effort="0" lower="-2.0943951023931953" upper="2.0943951023931953" velocity="3.1415926535897931"/>
  </joint>
  <joint name="joint_a7" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="link_6"/>
    <child link="link_7"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-3.0543261909900767" upper="3.0543261909900767" velocity="3.1415926535897931"/>
  </joint>
  <joint name="joint_a7-tool0" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.126"/>
    <parent link="link_7"/>
    <child link="tool0"/>
  </joint>
</robot>
