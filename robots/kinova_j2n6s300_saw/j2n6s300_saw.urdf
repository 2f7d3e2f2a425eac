<?xml version="1.0"?>
<!--
  Kinova Jaco 2 j2n6s300 (6 DOF, NON-spherical "curved" wrist) with the hand removed and the
  cutbench circular-saw fixture (aluminium clamp + Dremel 100 + 1-1/4 in blade) on joint 6.

  Mesh-free: every collision shape is a URDF primitive (cylinder / sphere / box).
  Written for cutbench from the parameter tables in shared/reference/jaco2_j2n6s300.md, which
  summarises Kinovarobotics/kinova-ros (kinova_description j2n6s300.xacro, kinova_inertial.xacro;
  BSD-3-Clause, see LICENSE). Derivation, sources and limitations: README.md.

  Conventions
  * Units: m, kg, kg m^2, rad, rad/s, N m.
  * Every arm joint turns about +z of its child frame. URDF angle = Kinova driver angle
    (no offset, no sign flip), so recorded joint_state positions can be used directly.
  * pi = 3.141592653589793, pi/2 = 1.5707963267948966, pi/3 = 1.0471975511965976.
  * Limits: velocity = KA-75+ / KA-58 datasheet maximum speed (36 deg/s, 48 deg/s).
    effort = actuator PEAK torque (KA-75+ 30.5 N m, KA-58 6.8 N m), deliberately NOT the
    40/80/40/20/20/20 N m of kinova-ros, which exceed what the actuators can deliver.
  * Inertia tensors are diagonal, about the COM, in link axes (solid-cylinder formulas).
  * Joint friction and damping are not modelled here (0); see README "Known limitations".
-->
<robot name="j2n6s300_saw">

  <!-- ============================ links ============================ -->

  <!-- Base: origin on the mounting face, z up. Robot "front" (work area) is -y. -->
  <link name="j2n6s300_link_base">
    <inertial>
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <mass value="0.46784"/>
      <inertia ixx="9.5127e-4" ixy="0" ixz="0" iyy="9.5127e-4" iyz="0" izz="3.74272e-4"/>
    </inertial>
    <collision name="base_body">
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.15"/></geometry>
    </collision>
  </link>

  <!-- Shoulder. Frame at the top of the base, z pointing DOWN (joint_1 rpy = (0, pi, 0)). -->
  <link name="j2n6s300_link_1">
    <inertial>
      <origin xyz="0 -0.002 -0.0605" rpy="0 0 0"/>
      <mass value="0.7477"/>
      <inertia ixx="1.52032e-3" ixy="0" ixz="0" iyy="1.52032e-3" iyz="0" izz="5.9816e-4"/>
    </inertial>
    <collision name="shoulder_body">
      <origin xyz="0 0 -0.061875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.11375"/></geometry>
    </collision>
  </link>

  <!-- Upper arm (D2 = 0.41 m), along -y of its frame. -->
  <link name="j2n6s300_link_2">
    <inertial>
      <origin xyz="0 -0.2065 -0.01" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="1.05022e-2" ixy="0" ixz="0" iyy="7.92e-4" iyz="0" izz="1.05022e-2"/>
    </inertial>
    <collision name="upper_arm_tube">
      <!-- cylinder axis (local z) turned onto the link's y axis -->
      <origin xyz="0 -0.205 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.41"/></geometry>
    </collision>
  </link>

  <!-- Forearm (D3 = 0.2073 m), along +y of its frame, offset -0.0114 m in z (e2 = 0.0098 m net). -->
  <link name="j2n6s300_link_3">
    <inertial>
      <origin xyz="0 0.081 -0.0086" rpy="0 0 0"/>
      <mass value="0.6763"/>
      <inertia ixx="1.42022e-3" ixy="0" ixz="0" iyy="3.04335e-4" iyz="0" izz="1.42022e-3"/>
    </inertial>
    <collision name="elbow">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <collision name="forearm_tube">
      <origin xyz="0 0.095 -0.0114" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.19"/></geometry>
    </collision>
  </link>

  <!--
    Wrist links 4 and 5: each is a 0.0741 m segment bent 30 deg off its joint axis (two 60 deg
    bends in total). The segment runs from the link origin to (0, -0.03703, -0.06414), i.e. along
    (0, -sin 30, -cos 30); a cylinder's local z is turned onto it by roll = 150 deg = 5 pi/6.
    Inertia: kinova_inertial.xacro computed the cylinder (h 0.02, r 0.04) tensor with 0.1785 kg
    although it declares 0.426367 kg. Here the declared mass is kept and the tensor is scaled
    by 0.426367 / 0.1785 = 2.38861 (xacro: 7.73497e-5, 7.73497e-5, 1.428e-4), so that mass and
    inertia are consistent.
  -->
  <link name="j2n6s300_link_4">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="1.84758e-4" ixy="0" ixz="0" iyy="1.84758e-4" iyz="0" izz="3.41094e-4"/>
    </inertial>
    <collision name="wrist_1_segment">
      <origin xyz="0 -0.018515 -0.03207" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.035" length="0.0741"/></geometry>
    </collision>
  </link>

  <link name="j2n6s300_link_5">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="1.84758e-4" ixy="0" ixz="0" iyy="1.84758e-4" iyz="0" izz="3.41094e-4"/>
    </inertial>
    <collision name="wrist_2_segment">
      <origin xyz="0 -0.018515 -0.03207" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.035" length="0.0741"/></geometry>
    </collision>
  </link>

  <!--
    Joint-6 output ring (the hand_3finger of kinova-ros is removed). Origin = the flange the
    fixture bolts to; tool axis = -z. The ring gets a small placeholder inertial (0.05 kg solid
    cylinder r 0.035, h 0.02, centred 0.01 m below the flange) only because rapier needs a
    positive mass on every dynamic link; the measured payload is on saw_fixture.
  -->
  <link name="j2n6s300_link_6">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.69792e-5" ixy="0" ixz="0" iyy="1.69792e-5" iyz="0" izz="3.06250e-5"/>
    </inertial>
    <collision name="output_ring">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.02"/></geometry>
    </collision>
  </link>

  <!--
    Saw fixture + Dremel 100 + cable share + fasteners, i.e. the whole payload below the
    joint-6 output as estimated from the dataset's static torques (total 1.55-1.75 kg, COM
    0.12-0.14 m along -z6). Frame = link_6 frame. Inertia: solid cylinder m 1.65 kg,
    r 0.03 m, h 0.29 m, axis z: Ixx = Iyy = m (3 r^2 + h^2) / 12, Izz = m r^2 / 2.
    Collision: clamp (r 0.0325) to 0.11 m, slotted tube (r 0.0275) to 0.28 m, Dremel nose
    (r 0.01) to 0.295 m below the flange; 5 mm clear above the blade.
  -->
  <link name="saw_fixture">
    <inertial>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <mass value="1.65"/>
      <inertia ixx="1.19350e-2" ixy="0" ixz="0" iyy="1.19350e-2" iyz="0" izz="7.42500e-4"/>
    </inertial>
    <collision name="clamp">
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0325" length="0.09"/></geometry>
    </collision>
    <collision name="tube">
      <origin xyz="0 0 -0.195" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0275" length="0.17"/></geometry>
    </collision>
    <collision name="dremel_nose">
      <origin xyz="0 0 -0.2875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.015"/></geometry>
    </collision>
  </link>

  <!--
    1-1/4 in (31.8 mm) mini circular saw blade, perpendicular to the tool axis. Origin = blade
    centre, 0.30 m below the flange on the tool axis (range 0.26-0.35 m, see README).
    Inertia: thin solid disc m 0.008 kg, r 0.0159 m, h 0.0007 m, axis z (the spin axis).
  -->
  <link name="saw_blade">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.008"/>
      <inertia ixx="5.05947e-7" ixy="0" ixz="0" iyy="5.05947e-7" iyz="0" izz="1.01124e-6"/>
    </inertial>
    <collision name="blade_disc">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0159" length="0.0007"/></geometry>
    </collision>
  </link>

  <!--
    Kinova's default 0.16 m tool point (D6), the frame of the driver's tool_pose. A pure frame:
    no inertial, no geometry. Its z axis is the tool axis pointing away from the wrist.
  -->
  <link name="j2n6s300_end_effector"/>

  <!-- ============================ joints ============================ -->

  <joint name="j2n6s300_joint_1" type="continuous">
    <parent link="j2n6s300_link_base"/>
    <child link="j2n6s300_link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="30.5" velocity="0.6283"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <!-- position limits 47 deg .. 313 deg -->
  <joint name="j2n6s300_joint_2" type="revolute">
    <parent link="j2n6s300_link_1"/>
    <child link="j2n6s300_link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8203047484373349" upper="5.462880558742252" effort="30.5" velocity="0.6283"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <!-- position limits 19 deg .. 341 deg -->
  <joint name="j2n6s300_joint_3" type="revolute">
    <parent link="j2n6s300_link_2"/>
    <child link="j2n6s300_link_3"/>
    <origin xyz="0 -0.410 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.33161255787892263" upper="5.951572749300664" effort="30.5" velocity="0.6283"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <joint name="j2n6s300_joint_4" type="continuous">
    <parent link="j2n6s300_link_3"/>
    <child link="j2n6s300_link_4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.8" velocity="0.8378"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <joint name="j2n6s300_joint_5" type="continuous">
    <parent link="j2n6s300_link_4"/>
    <child link="j2n6s300_link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.8" velocity="0.8378"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <joint name="j2n6s300_joint_6" type="continuous">
    <parent link="j2n6s300_link_5"/>
    <child link="j2n6s300_link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.8" velocity="0.8378"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <joint name="saw_fixture_joint" type="fixed">
    <parent link="j2n6s300_link_6"/>
    <child link="saw_fixture"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <joint name="saw_blade_joint" type="fixed">
    <parent link="saw_fixture"/>
    <child link="saw_blade"/>
    <origin xyz="0 0 -0.30" rpy="0 0 0"/>
  </joint>

  <!-- rpy (pi, 0, pi/2) as in kinova-ros since commit 60fbe1cb; (pi, 0, 0) is 90 deg off. -->
  <joint name="j2n6s300_joint_end_effector" type="fixed">
    <parent link="j2n6s300_link_6"/>
    <child link="j2n6s300_end_effector"/>
    <origin xyz="0 0 -0.1600" rpy="3.141592653589793 0 1.5707963267948966"/>
  </joint>

</robot>
