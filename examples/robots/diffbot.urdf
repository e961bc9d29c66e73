<?xml version="1.0"?>
<!-- A small differential-drive robot in the usual ROS style: base_footprint on the ground,
     base_link 5 cm above it, a chassis with an offset battery, a lidar, two wheels whose
     joints are rolled by -pi/2 so that their z axis is the axle, and a ball caster.
     Inertias are those of the primitive shapes (box, cylinder, sphere) with these masses.
     wmrsim import-urdf examples/robots/diffbot.urdf > diffbot.yaml  (docs/urdf.md) -->
<robot name="diffbot">
  <link name="base_footprint"/>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.018125" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.038125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.3 0.25 0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.3 0.25 0.1"/></geometry>
    </collision>
  </link>

  <link name="battery">
    <inertial>
      <mass value="1.2"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0016" iyz="0" izz="0.00208"/>
    </inertial>
    <visual><geometry><box size="0.12 0.08 0.04"/></geometry></visual>
  </link>
  <joint name="battery_joint" type="fixed">
    <parent link="base_link"/>
    <child link="battery"/>
    <origin xyz="0.05 0.03 0.06" rpy="0 0 0"/>
  </joint>

  <link name="lidar">
    <inertial>
      <mass value="0.17"/>
      <inertia ixx="7.4729e-05" ixy="0" ixz="0" iyy="7.4729e-05" iyz="0" izz="0.000104125"/>
    </inertial>
    <visual><geometry><cylinder radius="0.035" length="0.04"/></geometry></visual>
  </link>
  <joint name="lidar_joint" type="fixed">
    <parent link="base_link"/>
    <child link="lidar"/>
    <origin xyz="-0.02 0 0.12" rpy="0 0 0"/>
  </joint>

  <link name="wheel_left">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0001675" ixy="0" ixz="0" iyy="0.0001675" iyz="0" izz="0.00030375"/>
    </inertial>
    <collision><geometry><cylinder radius="0.045" length="0.025"/></geometry></collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left"/>
    <origin xyz="-0.04 0.13 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="wheel_right">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0001675" ixy="0" ixz="0" iyy="0.0001675" iyz="0" izz="0.00030375"/>
    </inertial>
    <collision><geometry><cylinder radius="0.045" length="0.025"/></geometry></collision>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right"/>
    <origin xyz="-0.04 -0.13 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="caster">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="8e-06" ixy="0" ixz="0" iyy="8e-06" iyz="0" izz="8e-06"/>
    </inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster"/>
    <origin xyz="0.11 0 -0.025" rpy="0 0 0"/>
  </joint>
</robot>
