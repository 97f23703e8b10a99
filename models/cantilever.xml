<!-- coilbench cantilever scene (template): a rod clamped at x = 0 (first edge's position and material frame,
     <pin id="0 1"/>), horizontal along +x, sagging under gravity.  Units: SI.
     Defaults = the 'cantilever' preset: L = 1 cm, dl = 0.2 mm (51 vertices), r0 = 1.6 mm ... here at
     dl = 1 mm (11 vertices) so the template stays short.  coilbench.mujoco.build rewrites the point list,
     mass, radius, edge and elasticity settings.  The rod is 0.3 m above the belt plane (no contact). -->
<mujoco model="coilbench-cantilever">
  <include file="scene.xml"/>
  <compiler autolimits="true"/>
  <option timestep="0.001" integrator="discrete" solver="Newton" gravity="0 0 -9.81"/>
  <worldbody>
    <flexcomp name="rod" type="direct" dim="1" radius="0.0016" mass="8.75e-5" rgba="0.2 0.4 0.9 1"
      point="0 0 0.3  0.001 0 0.3  0.002 0 0.3  0.003 0 0.3  0.004 0 0.3  0.005 0 0.3  0.006 0 0.3
             0.007 0 0.3  0.008 0 0.3  0.009 0 0.3  0.010 0 0.3">
      <contact contype="0" conaffinity="0" selfcollide="none"/>
      <edge equality="true" solref="-1e9 -63246" solimp="0.99 0.999 0.0001"/>
      <elasticity young="1.3e6" poisson="0" shear="433333.3"/>
      <pin id="0 1"/>
    </flexcomp>
  </worldbody>
</mujoco>
