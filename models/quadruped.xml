<!--
  quadcpg's own Go1-class quadruped, built from primitive geoms (no meshes, nothing copied).
  Proportions, masses, joint ranges and torque limits follow the published Unitree Go1 figures;
  models/README.md says where each number comes from. Leg order everywhere: LF, RF, LH, RH.
  Frames: x forward, y left, z up. Hip joint positive = leg swings backward (foot moves to -x);
  knee negative = folded, as on the Go1.
-->
<mujoco model="quadcpg_go1_class">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <default>
    <joint armature="0.01" damping="0.1"/>
    <geom contype="1" conaffinity="0" friction="0.8 0.02 0.01"/>
    <motor ctrllimited="true"/>
    <default class="abduction">
      <joint axis="1 0 0" range="-0.863 0.863"/>
      <motor ctrlrange="-23.7 23.7"/>
    </default>
    <default class="hip">
      <joint axis="0 1 0" range="-0.686 4.501"/>
      <motor ctrlrange="-23.7 23.7"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.818 -0.888"/>
      <motor ctrlrange="-35.55 35.55"/>
    </default>
    <default class="link">
      <geom group="1"/>
    </default>
    <default class="foot">
      <geom group="1" condim="3" rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.7 0.72 0.75" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="40 40" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1" rgba="0.8 0.8 0.8 1"/>
    <body name="trunk" pos="0 0 0.30">
      <freejoint name="root"/>
      <geom name="trunk_geom" type="box" size="0.1881 0.04675 0.057" mass="5.204" rgba="0.85 0.55 0.1 1"/>
      <geom name="head_geom" type="box" size="0.02 0.04 0.03" pos="0.205 0 0.01" mass="0" rgba="0.2 0.2 0.22 1"/>
    <body name="LF_hip" pos="0.18810 0.04675 0">
      <joint name="LF_abd" class="abduction"/>
      <geom name="LF_hip_geom" class="link" type="cylinder" size="0.046 0.02" pos="0 0.055 0" zaxis="0 1 0" mass="0.68" rgba="0.25 0.25 0.28 1"/>
      <body name="LF_thigh" pos="0 0.080 0">
        <joint name="LF_hip" class="hip"/>
        <geom name="LF_thigh_geom" class="link" type="capsule" size="0.0245" fromto="0 0 0 0 0 -0.213" mass="1.009" rgba="0.85 0.55 0.1 1"/>
        <body name="LF_calf" pos="0 0 -0.213">
          <joint name="LF_knee" class="knee"/>
          <geom name="LF_calf_geom" class="link" type="capsule" size="0.013" fromto="0 0 0 0 0 -0.19" mass="0.166" rgba="0.25 0.25 0.28 1"/>
          <geom name="LF_foot" class="foot" type="sphere" size="0.023" pos="0 0 -0.213" mass="0.03"/>
        </body>
      </body>
    </body>
    <body name="RF_hip" pos="0.18810 -0.04675 0">
      <joint name="RF_abd" class="abduction"/>
      <geom name="RF_hip_geom" class="link" type="cylinder" size="0.046 0.02" pos="0 -0.055 0" zaxis="0 1 0" mass="0.68" rgba="0.25 0.25 0.28 1"/>
      <body name="RF_thigh" pos="0 -0.080 0">
        <joint name="RF_hip" class="hip"/>
        <geom name="RF_thigh_geom" class="link" type="capsule" size="0.0245" fromto="0 0 0 0 0 -0.213" mass="1.009" rgba="0.85 0.55 0.1 1"/>
        <body name="RF_calf" pos="0 0 -0.213">
          <joint name="RF_knee" class="knee"/>
          <geom name="RF_calf_geom" class="link" type="capsule" size="0.013" fromto="0 0 0 0 0 -0.19" mass="0.166" rgba="0.25 0.25 0.28 1"/>
          <geom name="RF_foot" class="foot" type="sphere" size="0.023" pos="0 0 -0.213" mass="0.03"/>
        </body>
      </body>
    </body>
    <body name="LH_hip" pos="-0.18810 0.04675 0">
      <joint name="LH_abd" class="abduction"/>
      <geom name="LH_hip_geom" class="link" type="cylinder" size="0.046 0.02" pos="0 0.055 0" zaxis="0 1 0" mass="0.68" rgba="0.25 0.25 0.28 1"/>
      <body name="LH_thigh" pos="0 0.080 0">
        <joint name="LH_hip" class="hip"/>
        <geom name="LH_thigh_geom" class="link" type="capsule" size="0.0245" fromto="0 0 0 0 0 -0.213" mass="1.009" rgba="0.85 0.55 0.1 1"/>
        <body name="LH_calf" pos="0 0 -0.213">
          <joint name="LH_knee" class="knee"/>
          <geom name="LH_calf_geom" class="link" type="capsule" size="0.013" fromto="0 0 0 0 0 -0.19" mass="0.166" rgba="0.25 0.25 0.28 1"/>
          <geom name="LH_foot" class="foot" type="sphere" size="0.023" pos="0 0 -0.213" mass="0.03"/>
        </body>
      </body>
    </body>
    <body name="RH_hip" pos="-0.18810 -0.04675 0">
      <joint name="RH_abd" class="abduction"/>
      <geom name="RH_hip_geom" class="link" type="cylinder" size="0.046 0.02" pos="0 -0.055 0" zaxis="0 1 0" mass="0.68" rgba="0.25 0.25 0.28 1"/>
      <body name="RH_thigh" pos="0 -0.080 0">
        <joint name="RH_hip" class="hip"/>
        <geom name="RH_thigh_geom" class="link" type="capsule" size="0.0245" fromto="0 0 0 0 0 -0.213" mass="1.009" rgba="0.85 0.55 0.1 1"/>
        <body name="RH_calf" pos="0 0 -0.213">
          <joint name="RH_knee" class="knee"/>
          <geom name="RH_calf_geom" class="link" type="capsule" size="0.013" fromto="0 0 0 0 0 -0.19" mass="0.166" rgba="0.25 0.25 0.28 1"/>
          <geom name="RH_foot" class="foot" type="sphere" size="0.023" pos="0 0 -0.213" mass="0.03"/>
        </body>
      </body>
    </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="LF_abd_motor" joint="LF_abd" class="abduction"/>
    <motor name="LF_hip_motor" joint="LF_hip" class="hip"/>
    <motor name="LF_knee_motor" joint="LF_knee" class="knee"/>
    <motor name="RF_abd_motor" joint="RF_abd" class="abduction"/>
    <motor name="RF_hip_motor" joint="RF_hip" class="hip"/>
    <motor name="RF_knee_motor" joint="RF_knee" class="knee"/>
    <motor name="LH_abd_motor" joint="LH_abd" class="abduction"/>
    <motor name="LH_hip_motor" joint="LH_hip" class="hip"/>
    <motor name="LH_knee_motor" joint="LH_knee" class="knee"/>
    <motor name="RH_abd_motor" joint="RH_abd" class="abduction"/>
    <motor name="RH_hip_motor" joint="RH_hip" class="hip"/>
    <motor name="RH_knee_motor" joint="RH_knee" class="knee"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.30 1 0 0 0 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8 0 0.9 -1.8"/>
  </keyframe>
</mujoco>
