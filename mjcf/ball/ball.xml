<!-- A red foam ball, 0.20 m across. Derivation in README.md. The task attaches it with a free
     joint whose damping stands for rolling resistance. -->
<mujoco model="ball">
  <include file="../common/compiler.xml"/>
  <include file="../common/materials.xml"/>
  <worldbody>
    <body name="ball">
      <!-- Bits 1 and 2: the ball rolls on the floor and meets cars, keeper, walls and goals. -->
      <geom name="ball" type="sphere" size="0.1" mass="0.15" material="ball" contype="3" conaffinity="3"
            condim="3" friction="0.5 0.005 0.0001" solref="0.04 1"/>
    </body>
  </worldbody>
</mujoco>
