<!-- A goal, 0.90 m wide, 0.35 m high, 0.30 m deep. Its origin is the middle of the goal line on
     the ground; the mouth opens toward -x, the net (back panel) is at +x. The task attaches one
     blue (target) and one grey (own, ignored by the colour extractor). Derivation in README.md. -->
<mujoco model="goal">
  <include file="../common/compiler.xml"/>
  <include file="../common/materials.xml"/>
  <default>
    <default class="goal">
      <!-- Bit 2: the goal stops the ball, the cars and the keeper. -->
      <geom type="box" material="target_goal" contype="2" conaffinity="2" condim="3" group="1"/>
    </default>
  </default>
  <worldbody>
    <body name="goal" childclass="goal">
      <geom name="back" size="0.01 0.47 0.175" pos="0.31 0 0.175"/>
      <geom name="left_side" size="0.155 0.01 0.175" pos="0.155 0.46 0.175"/>
      <geom name="right_side" size="0.155 0.01 0.175" pos="0.155 -0.46 0.175"/>
      <geom name="crossbar" size="0.02 0.47 0.02" pos="0 0 0.35"/>
      <!-- The scoring region: the ball's centre inside this box (the whole ball over the line) is a goal. -->
      <site name="mouth" type="box" size="0.1 0.45 0.175" pos="0.2 0 0.175" group="5" rgba="0 0 1 0.2"/>
    </body>
  </worldbody>
</mujoco>
