<!-- The field: green carpet, four white lines, low walls. This is the arena (root) model of
     every task, so it carries the simulation options. Play area 3.6 x 2.4 m inside the lines,
     carpet and walls 0.4 m beyond them. Derivation in README.md. -->
<mujoco model="field">
  <include file="../common/compiler.xml"/>
  <include file="../common/visual.xml"/>
  <include file="../common/materials.xml"/>

  <option timestep="0.02" integrator="implicitfast" cone="pyramidal">
    <flag warmstart="enable"/>
  </option>

  <default>
    <default class="field">
      <default class="line">
        <!-- Lines are paint: 1 mm proud of the carpet, no collision. -->
        <geom type="box" material="line" contype="0" conaffinity="0" group="1"/>
      </default>
      <default class="wall">
        <geom type="box" material="wall" contype="2" conaffinity="2" condim="3" group="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Lights shade the overview camera only: robot cameras render with no light (see
         modsoccer/tasks/camera.py), so they see each material's exact flat colour. -->
    <light name="sun" directional="true" pos="0 0 4" dir="0.3 0.4 -1" diffuse="0.35 0.35 0.35"
           ambient="0 0 0" specular="0 0 0" castshadow="true"/>
    <!-- Bit 1: the carpet touches wheels and the ball only. -->
    <geom name="carpet" type="plane" size="2.2 1.6 0.1" material="carpet" contype="1" conaffinity="0"
          condim="3" friction="1 0.005 0.0001"/>
    <geom name="line_near" class="line" size="1.825 0.025 0.0005" pos="0 -1.2 0.0005"/>
    <geom name="line_far" class="line" size="1.825 0.025 0.0005" pos="0 1.2 0.0005"/>
    <geom name="line_target" class="line" size="0.025 1.225 0.0005" pos="1.8 0 0.0005"/>
    <geom name="line_own" class="line" size="0.025 1.225 0.0005" pos="-1.8 0 0.0005"/>
    <geom name="wall_near" class="wall" size="2.25 0.05 0.15" pos="0 -1.65 0.15"/>
    <geom name="wall_far" class="wall" size="2.25 0.05 0.15" pos="0 1.65 0.15"/>
    <geom name="wall_target" class="wall" size="0.05 1.6 0.15" pos="2.25 0 0.15"/>
    <geom name="wall_own" class="wall" size="0.05 1.6 0.15" pos="-2.25 0 0.15"/>
    <site name="target_goal" pos="1.8 0 0" group="5"/>
    <site name="own_goal" pos="-1.8 0 0" quat="0 0 0 1" group="5"/>
    <camera name="overview" pos="0 -3.3 3.9" xyaxes="1 0 0 0 0.766 0.643" fovy="45"/>
  </worldbody>
</mujoco>
