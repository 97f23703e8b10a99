<!-- coilbench cantilever for MuJoCo 3.x (backend 'mujoco-cable'): a cable clamped at its root
     (initial="none", welded to the 'clamp' body), horizontal along +x, sagging under gravity.  Units: SI.
     Defaults: 16 cm long, dl = 8 mm (21 vertices).  coilbench.mujoco.cable rewrites vertex list, moduli,
     damping and geom.  The rod is 0.3 m above the belt plane and does not collide. -->
<mujoco model="coilbench-cable-cantilever">
  <include file="scene.xml"/>
  <extension>
    <plugin plugin="mujoco.elasticity.cable"/>
  </extension>
  <option timestep="0.001" integrator="implicitfast" solver="Newton" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="clamp" pos="0 0 0.3">  <!-- CANTILEVER_HEIGHT [m] -->
      <composite prefix="rod" type="cable" initial="none"
        vertex="0 0 0  0.008 0 0  0.016 0 0  0.024 0 0  0.032 0 0  0.040 0 0  0.048 0 0  0.056 0 0
                0.064 0 0  0.072 0 0  0.080 0 0  0.088 0 0  0.096 0 0  0.104 0 0  0.112 0 0  0.120 0 0
                0.128 0 0  0.136 0 0  0.144 0 0  0.152 0 0  0.160 0 0">
        <plugin plugin="mujoco.elasticity.cable">
          <config key="twist" value="433333.3"/>
          <config key="bend" value="1.3e6"/>
          <config key="vmax" value="0"/>
        </plugin>
        <!-- critical damping of the first bending mode: 2 (E I / dl) / omega_1 [N m s/rad] -->
        <joint kind="main" damping="4.6e-4"/>
        <geom type="capsule" size="0.0016" mass="7.6e-5" rgba="0.2 0.4 0.9 1" contype="0" conaffinity="0"/>
      </composite>
    </body>
  </worldbody>
</mujoco>
