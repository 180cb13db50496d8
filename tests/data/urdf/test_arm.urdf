<?xml version="1.0" encoding="UTF-8"?>
<!--
  test_arm.urdf: a synthetic 6-axis arm for meta's URDF importer tests (not a real robot).
  Reference forward kinematics: tests/reference/urdf_fk.py, table tests/data/urdf/test_arm_fk.csv
  (base "world", tip "tool0").

  Chain world -> tool0, what each joint exercises:
    world_to_base  fixed       non-zero xyz and rpy
    joint_1        revolute    axis 0 0 1, <origin> with xyz only (rpy defaults to 0 0 0)
    joint_2        revolute    axis 0 1 0, rpy 0.3 -1.2 2.5
    joint_3        prismatic   axis 1 0 0, pitch near pi/2 (1.5707963); xyz in exponent notation
    elbow_offset   fixed       in the middle of the chain, with an offset
    joint_4        continuous  axis 0 0 -1, no <origin> element at all, no <limit>
    joint_5        revolute    axis 1 1 0 (not unit length: normalize), xyz with a double space
    joint_6        prismatic   no <axis> element (default 1 0 0)
    tool0_joint    fixed       flange to tool0
  Off the chain (must not change the result): camera_joint (side branch on link_2), aux_joint
  (side branch on link_4, revolute with <mimic>), tcp_joint and finger_joint (beyond the tip),
  a <transmission> and a <gazebo> block with nested <joint> elements.
  Elements are not in chain order on purpose.
-->
<robot name="test_arm">

  <material name="grey">
    <color rgba="0.5 0.5 0.5 1.0"/>
  </material>

  <!-- the root link: no parent joint -->
  <link name="world"/>

  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0.45 -0.2 0.12" rpy="0.05 -0.1 0.7"/>
  </joint>

  <!-- base: inertial, visual and collision blocks that a kinematics parser skips -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.08" length="0.1"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.08" length="0.1"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="150" velocity="2.0"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>

  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.1 0.1 0.12"/>
      </geometry>
    </visual>
  </link>

  <!-- joint_3 is declared before joint_2 and before its links -->
  <joint name="joint_3" type="prismatic">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.35 1.5e-2 -3.0E-2" rpy="0.4 1.5707963 -0.6"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.05" upper="0.25" effort="300" velocity="0.3"/>
  </joint>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.05 0.02 0.12" rpy="0.3 -1.2 2.5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.6" effort="150" velocity="2.0"/>
  </joint>

  <link name="link_2">
    <visual>
      <origin xyz="0.175 0 0" rpy="0 1.5707963 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.35"/>
      </geometry>
    </visual>
  </link>

  <!-- side branch on link_2: not on the path to tool0 -->
  <joint name="camera_joint" type="fixed">
    <parent link="link_2"/>
    <child link="camera_link"/>
    <origin xyz="0.1 0.05 0.06" rpy="0 0.4 0"/>
  </joint>
  <link name="camera_link"/>

  <link name="link_3"/>

  <joint name="elbow_offset" type="fixed">
    <parent link="link_3"/>
    <child link="link_3b"/>
    <origin xyz="0.03 -0.08 0.11" rpy="-0.5 0.25 1.1"/>
  </joint>

  <link name="link_3b"/>

  <!-- no <origin>: identity placement; continuous: no limits -->
  <joint name="joint_4" type="continuous">
    <parent link="link_3b"/>
    <child link="link_4"/>
    <axis xyz="0 0 -1"/>
  </joint>

  <link name="link_4"/>

  <!-- side branch on link_4, with a mimic tag -->
  <joint name="aux_joint" type="revolute">
    <parent link="link_4"/>
    <child link="aux_link"/>
    <origin xyz="0 0.04 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="joint_4" multiplier="0.5" offset="0.1"/>
  </joint>
  <link name="aux_link"/>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.0  0.01 0.28" rpy="-0.7 0.2 0.9"/>
    <axis xyz="1 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="3.0"/>
  </joint>

  <link name="link_5"/>

  <!-- no <axis>: default 1 0 0 -->
  <joint name="joint_6" type="prismatic">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.02 0 0.09" rpy="1.1 -0.3 0.2"/>
    <limit lower="0.0" upper="0.12" effort="80" velocity="0.2"/>
  </joint>

  <link name="link_6"/>

  <joint name="tool0_joint" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0.0 0.065" rpy="3.14159 0 -1.5707963"/>
  </joint>

  <link name="tool0"/>

  <!-- beyond the tip -->
  <joint name="tcp_joint" type="fixed">
    <parent link="tool0"/>
    <child link="tcp_link"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
  </joint>
  <link name="tcp_link"/>

  <joint name="finger_joint" type="prismatic">
    <parent link="tool0"/>
    <child link="finger_link"/>
    <origin xyz="0 0.02 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.1"/>
  </joint>
  <link name="finger_link">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <!-- nested <joint> elements that are not kinematic joints -->
  <transmission name="joint_1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint_1">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="joint_1_motor">
      <mechanicalReduction>100</mechanicalReduction>
    </actuator>
  </transmission>

  <gazebo reference="link_2">
    <material>Gazebo/Grey</material>
  </gazebo>

</robot>
