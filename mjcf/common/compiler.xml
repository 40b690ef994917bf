<!-- Compiler settings shared by every model, so that attached models never conflict. -->
<mujoco model="modsoccer_compiler">
  <compiler angle="radian" autolimits="true"/>
</mujoco>
