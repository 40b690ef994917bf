<!-- The keeper alone on a patch of carpet, for a look in MuJoCo's viewer (python -m mujoco.viewer
     --mjcf=mjcf/keeper/scene.xml). The tasks do not use this file: they attach keeper.xml to the field,
     with the joints that composer adds. -->
<mujoco model="keeper_scene">
  <include file="keeper.xml"/>
  <include file="../common/visual.xml"/>
  <option timestep="0.02" integrator="implicitfast"/>
  <asset>
    <material name="scene_carpet" rgba="0.10 0.50 0.16 1" emission="1" specular="0"/>
  </asset>
  <worldbody>
    <light name="scene_sun" directional="true" pos="0 0 3" dir="0.3 0.4 -1" diffuse="0.35 0.35 0.35"/>
    <geom name="scene_floor" type="plane" size="2 2 0.1" material="scene_carpet" contype="1" conaffinity="0"/>
    <camera name="scene_view" pos="1.2 -1.2 1.0" xyaxes="0.707 0.707 0 -0.38 0.38 0.84"/>
  </worldbody>
</mujoco>
