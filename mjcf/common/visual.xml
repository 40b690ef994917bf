<!-- Rendering settings shared by every scene. Shadows and multisampling are off: on Mesa's
     llvmpipe they cost ~40x (35-45 ms a frame against ~1 ms), and multisampling blends colours
     at blob edges. The headlight adds nothing, so emissive materials show their exact rgba. -->
<mujoco model="modsoccer_visual">
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <rgba haze="0 0 0 1"/>
    <map znear="0.01" zfar="50"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
</mujoco>
