<?xml version="1.0"?>
<!--
  A geometric adult human for shieldbench (about 1.76 m, 75 kg): legs, torso and head fixed, two arms with
  4 revolute joints each (shoulder flexion, shoulder adduction, shoulder rotation, elbow flexion).

  Base frame (link "legs"): on the floor, midway between the feet; x forward (the way the human faces),
  y to the human's left, z up. The pelvis is 0.95 m above the floor, the shoulder joints 1.42 m, 0.42 m apart.
  Zero angles: standing, arms hanging straight down. Positive angles follow the anatomical names: flexion
  raises the arm (or forearm) forward, adduction moves it towards the body's midline, rotation is internal
  rotation. Upper arm 0.30 m (shoulder to elbow), forearm and hand 0.35 m (elbow to finger tips).

  Ranges of motion: normal adult ranges as tabulated by the American Academy of Orthopaedic Surgeons:
  shoulder flexion 180 deg, extension 60 deg; abduction 180 deg (adduction across the body taken as 30 deg);
  internal rotation 70 deg, external rotation 90 deg; elbow flexion 150 deg. Velocity 1.7104 rad/s as in the
  thesis. Efforts (N m) are plausible adult maxima, several times the ~11 N m that gravity needs at the
  shoulder with the arm stretched out.

  Masses: segment fractions of a 75 kg body (Winter's anthropometric table: trunk 49.7 %, head 8.1 %, upper
  arm 2.8 %, forearm and hand 2.2 %, both legs 32.2 %); the two small links between the shoulder joints carry
  0.1 kg each so that every moving body has mass. Inertias: solid cylinders of the segment.

  Collision: Newton capsules (<capsule radius height>, along z of the origin, height = segment between the cap
  centres): legs r 0.065, torso r 0.14, head r 0.10, upper arms r 0.055, forearms r 0.05; at zero angles
  the hanging arms clear the torso (1.5 cm) and the legs (0.5 cm).
-->
<robot name="human">
  <link name="legs">
    <inertial>
      <origin xyz="0 0 0.47" rpy="0 0 0"/>
      <mass value="24.2"/>
      <inertia ixx="1.97795" ixy="0" ixz="0" iyy="1.97795" iyz="0" izz="0.39204"/>
    </inertial>
    <collision>
      <origin xyz="0 0.09 0.465" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.065" height="0.8"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.09 0.465" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.065" height="0.8"/>
      </geometry>
    </collision>
  </link>
  <joint name="pelvis_joint" type="fixed">
    <parent link="legs"/>
    <child link="torso"/>
    <origin xyz="0 0 0.95" rpy="0 0 0"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.23" rpy="0 0 0"/>
      <mass value="37.3"/>
      <inertia ixx="1.22841" ixy="0" ixz="0" iyy="1.22841" iyz="0" izz="0.36554"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.23" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.14" height="0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="neck_joint" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.55" rpy="0 0 0"/>
  </joint>
  <link name="head">
    <inertial>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <mass value="6.1"/>
      <inertia ixx="0.04961" ixy="0" ixz="0" iyy="0.04961" iyz="0" izz="0.03050"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.1" height="0.06"/>
      </geometry>
    </collision>
  </link>
  <joint name="left_shoulder_flexion" type="revolute">
    <parent link="torso"/>
    <child link="left_shoulder_flexion_link"/>
    <origin xyz="0 0.21 0.47" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0472" upper="3.1416" effort="80.0" velocity="1.7104"/>
  </joint>
  <link name="left_shoulder_flexion_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00004"/>
    </inertial>
  </link>
  <joint name="left_shoulder_adduction" type="revolute">
    <parent link="left_shoulder_flexion_link"/>
    <child link="left_shoulder_adduction_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.1416" upper="0.5236" effort="80.0" velocity="1.7104"/>
  </joint>
  <link name="left_shoulder_adduction_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00004"/>
    </inertial>
  </link>
  <joint name="left_shoulder_rotation" type="revolute">
    <parent link="left_shoulder_adduction_link"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.5708" upper="1.2217" effort="40.0" velocity="1.7104"/>
  </joint>
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.01734" ixy="0" ixz="0" iyy="0.01734" iyz="0" izz="0.00318"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.055" height="0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="left_elbow_flexion" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.618" effort="60.0" velocity="1.7104"/>
  </joint>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <mass value="1.65"/>
      <inertia ixx="0.01787" ixy="0" ixz="0" iyy="0.01787" iyz="0" izz="0.00206"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.05" height="0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="right_shoulder_flexion" type="revolute">
    <parent link="torso"/>
    <child link="right_shoulder_flexion_link"/>
    <origin xyz="0 -0.21 0.47" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0472" upper="3.1416" effort="80.0" velocity="1.7104"/>
  </joint>
  <link name="right_shoulder_flexion_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00004"/>
    </inertial>
  </link>
  <joint name="right_shoulder_adduction" type="revolute">
    <parent link="right_shoulder_flexion_link"/>
    <child link="right_shoulder_adduction_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.1416" upper="0.5236" effort="80.0" velocity="1.7104"/>
  </joint>
  <link name="right_shoulder_adduction_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00004"/>
    </inertial>
  </link>
  <joint name="right_shoulder_rotation" type="revolute">
    <parent link="right_shoulder_adduction_link"/>
    <child link="right_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.2217" effort="40.0" velocity="1.7104"/>
  </joint>
  <link name="right_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.01734" ixy="0" ixz="0" iyy="0.01734" iyz="0" izz="0.00318"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.055" height="0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="right_elbow_flexion" type="revolute">
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.618" effort="60.0" velocity="1.7104"/>
  </joint>
  <link name="right_forearm">
    <inertial>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <mass value="1.65"/>
      <inertia ixx="0.01787" ixy="0" ixz="0" iyy="0.01787" iyz="0" izz="0.00206"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.05" height="0.3"/>
      </geometry>
    </collision>
  </link>
</robot>
