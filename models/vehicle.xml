<!--
  GA Urban Maglev test vehicle: 4 m x 2.6 m x 3 m (paper Table 1).

  primary    free body carrying the levitation and propulsion Halbach arrays on both sides
             (4137 kg, paper); the magnet-segment sites (lev_*, lsm_*) and wheel sites are
             added by maglev_mj.model for the scenario's segment count and wheelbase.
  secondary  cabin, structure and water ballast (total mass - 4137 kg) on the secondary
             suspension: vertical and lateral slides, roll, pitch and yaw hinges. Stiffness,
             damping and spring preload are set per scenario from the suspension frequencies.

  vehicle.modules > 1 (the full-size vehicle): primary is magnet module 0 (its sites m0_*), the
  secondary is the car body and gains susp_yaw (its hinges over module 0's centre), and
  maglev_mj.model adds modules 1 .. N-1 as children of the secondary, each on five joints
  module_<i>_vertical/lateral/roll/pitch/yaw (the tree: maglev_mj/model.py docstring).

  Body frame: x forward, y left, z up; the primary origin is its centre of mass.
  Positions below are those of the default scenario; maglev_mj.model rewrites every
  mass-, geometry- and suspension-dependent value through MjSpec.
-->
<mujoco model="urban_maglev_vehicle">
  <default>
    <default class="vehicle">
      <geom group="1" contype="0" conaffinity="0"/>
      <default class="chassis">
        <geom type="box" material="steel"/>
      </default>
      <default class="magnet">
        <geom type="box" material="magnet"/>
      </default>
      <default class="wheel">
        <!-- cylinder axis along body y (lateral) for start-off and vertical wheels -->
        <geom type="cylinder" material="rubber" euler="90 0 0"/>
      </default>
      <default class="guide_wheel">
        <!-- axis vertical: rolls on the guideway beam's side faces -->
        <geom type="cylinder" material="rubber"/>
      </default>
      <default class="shell">
        <geom type="box" material="shell" rgba="0.92 0.93 0.95 0.35"/>
      </default>
      <default class="suspension">
        <!-- stiffness, damping and springref are computed from SuspensionParams -->
        <joint type="slide" limited="false" armature="0"/>
      </default>
      <site group="3" size="0.03" rgba="0.1 0.8 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <!-- primary centre of mass 0.35 m above the ladder track at rest (VehicleParams) -->
    <body name="primary" childclass="vehicle" pos="3 0 0.35">
      <freejoint name="primary"/>
      <!-- uniform 4 m x 2.6 m x 0.7 m box of 4137 kg; rewritten per scenario -->
      <inertial pos="0 0 0" mass="4137" diaginertia="2500 5684 7843"/>
      <geom name="chassis_left" class="chassis" size="2.0 0.18 0.30" pos="0 1.12 0"/>
      <geom name="chassis_right" class="chassis" size="2.0 0.18 0.30" pos="0 -1.12 0"/>
      <geom name="chassis_deck" class="chassis" size="2.0 1.30 0.06" pos="0 0 0.30"/>

      <!-- secondary centre of mass 1.6 m above the ladder track: 1.25 m above the primary's -->
      <body name="secondary" pos="0 0 1.25">
        <joint name="susp_vertical" class="suspension" axis="0 0 1"/>
        <joint name="susp_lateral" class="suspension" axis="0 1 0"/>
        <joint name="susp_roll" class="suspension" type="hinge" axis="1 0 0"/>
        <joint name="susp_pitch" class="suspension" type="hinge" axis="0 1 0"/>
        <joint name="susp_yaw" class="suspension" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="4863" diaginertia="4700 8400 9200"/>
        <geom name="cabin" class="shell" size="2.0 1.30 1.10"/>
        <site name="secondary_accel" pos="0 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
