<!-- A 4-wheel-steered RC soccer car, 0.40 m long, with a camera tilted 26 degrees down.
     Every dimension, mass and gain is derived in README.md beside this file. The model's origin
     is on the ground below the chassis centre, x forward, y left, z up. -->
<mujoco model="car">
  <include file="../common/compiler.xml"/>
  <include file="../common/materials.xml"/>

  <default>
    <default class="car">
      <joint damping="0" armature="0"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <!-- Bit 2: collides with the keeper, the ball and the walls, never the floor. -->
        <geom group="3" contype="2" conaffinity="2" condim="3" friction="0.6 0.005 0.0001"/>
        <default class="wheel_collision">
          <!-- Bit 1 only: a wheel touches the floor (and the ball) and nothing else. A sphere
               centred on the axle gives one contact point, which cannot crab (MuJoCo #57). -->
          <geom type="sphere" size="0.05" contype="0" conaffinity="1" mass="0.1"
                friction="1.2 0.005 0.0001" solref="0.04 1"/>
        </default>
      </default>
      <default class="steer">
        <joint type="hinge" axis="0 0 1" range="-0.45 0.45" damping="0.05" armature="0.001"/>
        <position kp="8" kv="0.3" ctrlrange="-0.45 0.45"/>
      </default>
      <default class="drive">
        <joint type="hinge" axis="0 1 0" damping="0.002" armature="0.0005"/>
        <velocity kv="0.08" ctrlrange="-15 15" forcerange="-0.6 0.6"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.05" childclass="car">
      <geom name="chassis_collision" class="collision" type="box" size="0.2 0.1 0.03" pos="0 0 0.04" mass="1.6"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.2 0.1 0.03" pos="0 0 0.04" material="car_body"/>
      <geom name="bumper_visual" class="visual" type="box" size="0.01 0.1 0.02" pos="0.2 0 0.02" material="trim"/>
      <geom name="mast_visual" class="visual" type="cylinder" size="0.012 0.04" pos="0.15 0 0.11" material="trim"/>
      <camera name="eye" pos="0.17 0 0.17" xyaxes="0 -1 0 0.43837 0 0.89879" fovy="60"/>
      <site name="eye_site" pos="0.17 0 0.17" size="0.01" group="5"/>

      <body name="front_left_steer" pos="0.14 0.11 0">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="front_left_steer" class="steer"/>
        <body name="front_left_wheel">
          <joint name="front_left_drive" class="drive"/>
          <geom name="front_left_wheel_collision" class="wheel_collision"/>
          <geom name="front_left_wheel_visual" class="visual" type="cylinder" size="0.05 0.02" zaxis="0 1 0" material="tyre"/>
        </body>
      </body>
      <body name="front_right_steer" pos="0.14 -0.11 0">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="front_right_steer" class="steer"/>
        <body name="front_right_wheel">
          <joint name="front_right_drive" class="drive"/>
          <geom name="front_right_wheel_collision" class="wheel_collision"/>
          <geom name="front_right_wheel_visual" class="visual" type="cylinder" size="0.05 0.02" zaxis="0 1 0" material="tyre"/>
        </body>
      </body>
      <body name="rear_left_steer" pos="-0.14 0.11 0">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="rear_left_steer" class="steer"/>
        <body name="rear_left_wheel">
          <joint name="rear_left_drive" class="drive"/>
          <geom name="rear_left_wheel_collision" class="wheel_collision"/>
          <geom name="rear_left_wheel_visual" class="visual" type="cylinder" size="0.05 0.02" zaxis="0 1 0" material="tyre"/>
        </body>
      </body>
      <body name="rear_right_steer" pos="-0.14 -0.11 0">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="rear_right_steer" class="steer"/>
        <body name="rear_right_wheel">
          <joint name="rear_right_drive" class="drive"/>
          <geom name="rear_right_wheel_collision" class="wheel_collision"/>
          <geom name="rear_right_wheel_visual" class="visual" type="cylinder" size="0.05 0.02" zaxis="0 1 0" material="tyre"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- The task drives the rear pair with the opposite sign of the front pair (4WS). -->
    <position name="front_left_steer" class="steer" joint="front_left_steer"/>
    <position name="front_right_steer" class="steer" joint="front_right_steer"/>
    <position name="rear_left_steer" class="steer" joint="rear_left_steer"/>
    <position name="rear_right_steer" class="steer" joint="rear_right_steer"/>
    <velocity name="front_left_drive" class="drive" joint="front_left_drive"/>
    <velocity name="front_right_drive" class="drive" joint="front_right_drive"/>
    <velocity name="rear_left_drive" class="drive" joint="rear_left_drive"/>
    <velocity name="rear_right_drive" class="drive" joint="rear_right_drive"/>
  </actuator>
</mujoco>
