<!--
  Urban Maglev test facility: the vehicle on its guideway.

  The guideway geometry (beam, ladder tracks, LSM stators, guide faces) follows the track
  alignment and is generated into the `guideway` body by maglev_mj.model for each scenario.
  All geoms are visual: the magnetic forces and the wheel contacts are computed against the
  analytic alignment (maglev_mj.plant) and applied through xfrc_applied, so that a wheel
  rolling round the 50 m curve sees the true curved surface, not a polygon of boxes.
-->
<mujoco model="urban_maglev_scene">
  <!-- timestep and integrator are set per scenario: one step per PWM period by default -->
  <option timestep="0.0002" integrator="implicitfast" gravity="0 0 -9.80665">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720" azimuth="-120" elevation="-25"/>
    <quality shadowsize="4096"/>
    <map znear="0.01" zfar="500"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.42 0.47 0.40" rgb2="0.38 0.43 0.36"
             width="512" height="512"/>
    <material name="ground" texture="grid" texrepeat="40 40"/>
    <material name="concrete" rgba="0.70 0.70 0.68 1"/>
    <material name="steel" rgba="0.45 0.47 0.50 1"/>
    <material name="copper" rgba="0.72 0.45 0.20 1"/>
    <material name="aluminium" rgba="0.80 0.82 0.85 1"/>
    <material name="magnet" rgba="0.55 0.10 0.10 1"/>
    <material name="shell" rgba="0.92 0.93 0.95 1"/>
    <material name="rubber" rgba="0.10 0.10 0.10 1"/>
  </asset>

  <default>
    <!-- nothing collides: see the header -->
    <geom contype="0" conaffinity="0"/>
    <default class="guideway">
      <geom group="0" material="concrete"/>
    </default>
  </default>

  <include file="vehicle.xml"/>

  <worldbody>
    <light name="sun" pos="60 20 80" dir="-0.3 -0.2 -1" directional="true" castshadow="false"/>
    <!-- ground 5 m below the guideway datum (elevated guideway) -->
    <geom name="ground" type="plane" size="200 200 0.1" pos="60 30 -5" material="ground"/>
    <body name="guideway"/>
  </worldbody>
</mujoco>
