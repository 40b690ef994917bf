<!-- Flat colours shared by every model. Each material is fully emissive and has no specular
     term, and the scene has no light that adds to it (see visual.xml), so a pixel's colour is
     the material's rgba whatever the pose: colour thresholds never depend on lighting. -->
<mujoco model="modsoccer_materials">
  <asset>
    <material name="carpet" rgba="0.10 0.50 0.16 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="line" rgba="1.00 1.00 1.00 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="wall" rgba="0.22 0.22 0.25 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="ball" rgba="0.90 0.06 0.06 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="target_goal" rgba="0.06 0.18 0.90 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="own_goal" rgba="0.50 0.50 0.50 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="keeper" rgba="0.95 0.85 0.06 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="car_body" rgba="0.12 0.12 0.14 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="tyre" rgba="0.05 0.05 0.05 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="trim" rgba="0.35 0.35 0.38 1" emission="1" specular="0" shininess="0" reflectance="0"/>
  </asset>
</mujoco>
