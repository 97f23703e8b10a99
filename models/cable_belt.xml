<!-- coilbench belt scene for MuJoCo 3.x (backend 'mujoco-cable'): <composite type="cable"> with the
     mujoco.elasticity.cable plugin.  Units: SI.  Loads on its own in MuJoCo 3.11+ (surfacevel; 3.17 tested);
     MuJoCo 4 removed composite cables (use belt.xml there).
     Defaults: the coiling study's rod (r0 = 1.6 mm, rho = 1180 kg/m^3, E = 1.3 MPa, G = E/3) as a short
     vertical rod, 21 vertices at dl = 4 mm, its root (top) welded to the feeder (initial="none").
     coilbench.mujoco.cable rewrites the option, belt (solref and solimp as the rod's), vertex list, plugin
     moduli, joint damping and geom. -->
<mujoco model="coilbench-cable-belt">
  <include file="scene.xml"/>
  <extension>
    <plugin plugin="mujoco.elasticity.cable"/>
  </extension>
  <!-- implicitfast: joint damping is implicit; the plugin's moments are explicit (timestep [s]) -->
  <option timestep="0.0005" integrator="implicitfast" solver="Newton" gravity="0 0 -9.81"/>
  <worldbody>
    <!-- the feeder: moved kinematically down at v [m/s]; the cable's root is welded to it -->
    <body name="feeder" pos="0 0 0" gravcomp="1">
      <joint name="feeder_z" type="slide" axis="0 0 1"/>
      <geom name="feeder" type="sphere" size="0.002" mass="1" contype="0" conaffinity="0" rgba="1 0.3 0.3 1"/>
      <composite prefix="rod" type="cable" initial="none"
        vertex="0 0 0.09  0 0 0.086  0 0 0.082  0 0 0.078  0 0 0.074  0 0 0.070  0 0 0.066  0 0 0.062
                0 0 0.058  0 0 0.054  0 0 0.050  0 0 0.046  0 0 0.042  0 0 0.038  0 0 0.034  0 0 0.030
                0 0 0.026  0 0 0.022  0 0 0.018  0 0 0.014  0 0 0.010">
        <!-- bend = E [Pa], twist = G [Pa]; vmax only affects visualisation -->
        <plugin plugin="mujoco.elasticity.cable">
          <config key="twist" value="433333.3"/>
          <config key="bend" value="1.3e6"/>
          <config key="vmax" value="0"/>
        </plugin>
        <!-- joint damping [N m s/rad] = CABLE_DAMPING_STEPS (E I / dl) timestep: stiffness-proportional damping,
             zeta = CABLE_DAMPING_STEPS timestep omega / 2 in every mode (coilbench.mujoco.cable.cable_damping) -->
        <joint kind="main" damping="8.4e-6"/>
        <!-- capsule radius r0 [m]; mass per segment rho pi r0^2 dl [kg] -->
        <geom type="capsule" size="0.0016" mass="3.8e-5" rgba="0.2 0.4 0.9 1" condim="6"
              friction="0.5 0.0008 0.0008" solref="0.001 1"/>
      </composite>
    </body>
    <site name="nozzle" pos="0 0 0.05" size="0.003" rgba="1 0 0 1"/>
  </worldbody>
</mujoco>
