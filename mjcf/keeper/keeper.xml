<!-- A yellow wheeled keeper robot, 0.28 m across, driven as a unicycle in the field plane.
     Its base slides and turns on planar joints (x, y, yaw): the task sets the velocity servos
     from a forward speed and a turn rate, as a differential drive would. Derivation in
     README.md. -->
<mujoco model="keeper">
  <include file="../common/compiler.xml"/>
  <include file="../common/materials.xml"/>
  <default>
    <default class="keeper">
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <!-- Bit 2: meets the car, the ball, goals and walls; it never touches the floor. -->
        <geom group="3" contype="2" conaffinity="2" condim="3" friction="0.6 0.005 0.0001"/>
      </default>
      <default class="planar_slide">
        <joint type="slide" damping="0" armature="0.01"/>
        <velocity kv="60" ctrlrange="-1 1" forcerange="-15 15"/>
      </default>
      <default class="planar_turn">
        <joint type="hinge" axis="0 0 1" damping="0" armature="0.005"/>
        <velocity kv="4" ctrlrange="-4 4" forcerange="-8 8"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="keeper" childclass="keeper">
      <joint name="x" class="planar_slide" axis="1 0 0"/>
      <joint name="y" class="planar_slide" axis="0 1 0"/>
      <joint name="yaw" class="planar_turn"/>
      <geom name="body_collision" class="collision" type="cylinder" size="0.14 0.1" pos="0 0 0.12" mass="3"/>
      <geom name="body_visual" class="visual" type="cylinder" size="0.14 0.1" pos="0 0 0.12" material="keeper"/>
      <geom name="left_wheel_visual" class="visual" type="cylinder" size="0.05 0.015" pos="0 0.15 0.05" zaxis="0 1 0" material="tyre"/>
      <geom name="right_wheel_visual" class="visual" type="cylinder" size="0.05 0.015" pos="0 -0.15 0.05" zaxis="0 1 0" material="tyre"/>
      <camera name="eye" pos="0.14 0 0.2" xyaxes="0 -1 0 0.43837 0 0.89879" fovy="60"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="x" class="planar_slide" joint="x"/>
    <velocity name="y" class="planar_slide" joint="y"/>
    <velocity name="yaw" class="planar_turn" joint="yaw"/>
  </actuator>
</mujoco>
