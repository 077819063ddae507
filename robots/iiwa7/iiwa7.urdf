<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 7 R800 for shieldbench, written from the datasheet figures (not from KUKA's CAD).

  Kinematics: 7 revolute joints alternating about z and y (J4 about -y), all axes on the arm's centre line.
  Every link frame is parallel to the base frame at zero angles; the arm then points straight up:
    J1 0.150 m above the mounting flange, J2 0.340, J3 0.550, J4 0.740, J5 0.950, J6 1.140, J7 1.221,
    tool flange 1.266 (base-to-shoulder 0.34, shoulder-to-elbow 0.40, elbow-to-wrist 0.40, wrist-to-flange 0.126).
  J3, J5 and J7 turn about the link axis, so their heights only split the links where the real housings join.

  Limits: position, velocity (rad/s) and effort (N m) as in limits.toml (hardware values; shieldbench applies the
  0.035 rad buffer itself).

  Masses: link 1..7 3.5, 3.5, 4.1, 3.5, 2.2, 2.3, 3.1 kg and 1.8 kg for the base, about 24 kg in all as on the
  datasheet. Inertias: a solid cylinder of the link's capsule radius, as long as the capsule's segment plus one
  radius (at least one diameter), centred on the segment: ixx = iyy = m (3 r^2 + h^2) / 12, izz = m r^2 / 2.

  Collision: one capsule per link (Newton's <capsule radius height>, along the z axis of its origin, height = the
  segment between the cap centres), radii 0.06-0.095 m, enclosing the link's housings; consecutive capsules
  share the joint point between them, so the chain has no gaps at any angle. No visuals: the capsules show.
-->
<robot name="iiwa7">
  <link name="iiwa_link_0">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.00948" ixy="0" ixz="0" iyy="0.00948" iyz="0" izz="0.00812"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.095" height="0.09"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0"/>
    <child link="iiwa_link_1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="176.0" velocity="1.7104"/>
  </joint>
  <link name="iiwa_link_1">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.02686" ixy="0" ixz="0" iyy="0.02686" iyz="0" izz="0.01120"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.08" height="0.19"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1"/>
    <child link="iiwa_link_2"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="176.0" velocity="1.7104"/>
  </joint>
  <link name="iiwa_link_2">
    <inertial>
      <origin xyz="0 0 0.105" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.03013" ixy="0" ixz="0" iyy="0.03013" iyz="0" izz="0.01120"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.105" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.08" height="0.21"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2"/>
    <child link="iiwa_link_3"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="110.0" velocity="1.7453"/>
  </joint>
  <link name="iiwa_link_3">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="4.1"/>
      <inertia ixx="0.02812" ixy="0" ixz="0" iyy="0.02812" iyz="0" izz="0.01005"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.07" height="0.19"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3"/>
    <child link="iiwa_link_4"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="110.0" velocity="2.2689"/>
  </joint>
  <link name="iiwa_link_4">
    <inertial>
      <origin xyz="0 0 0.105" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.02715" ixy="0" ixz="0" iyy="0.02715" iyz="0" izz="0.00858"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.105" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.07" height="0.21"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4"/>
    <child link="iiwa_link_5"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="110.0" velocity="2.4435"/>
  </joint>
  <link name="iiwa_link_5">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.01425" ixy="0" ixz="0" iyy="0.01425" iyz="0" izz="0.00465"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.065" height="0.19"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5"/>
    <child link="iiwa_link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="40.0" velocity="3.1416"/>
  </joint>
  <link name="iiwa_link_6">
    <inertial>
      <origin xyz="0 0 0.0405" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.00719" ixy="0" ixz="0" iyy="0.00719" iyz="0" izz="0.00564"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0405" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.07" height="0.081"/>
      </geometry>
    </collision>
  </link>
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6"/>
    <child link="iiwa_link_7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543" upper="3.0543" effort="40.0" velocity="3.1416"/>
  </joint>
  <link name="iiwa_link_7">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="3.1"/>
      <inertia ixx="0.00651" ixy="0" ixz="0" iyy="0.00651" iyz="0" izz="0.00558"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.06" height="0.02"/>
      </geometry>
    </collision>
  </link>
</robot>
