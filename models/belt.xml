<!-- coilbench belt scene (template): a rod fed from a nozzle at height H onto a moving belt.
     Units: SI.  Defaults = the coiling study's rod (r0 = 1.6 mm, rho = 1180 kg/m^3, E = 1.3 MPa, nu = 0.5)
     at a short, small size so that the template loads and runs on its own: H = 5 cm, dl = 2.5 mm,
     a straight vertical rod of 41 vertices (10 cm) whose lowest vertex is 1 cm above the belt.
     coilbench.mujoco.build replaces: option, the belt's surfacevel/friction, the flexcomp's point list,
     radius, mass, contact, edge and elasticity settings, and adds the nozzle equalities.
     Vertex 0 is the free tip (lowest); the feeder body holds the vertices above the nozzle. -->
<mujoco model="coilbench-belt">
  <include file="scene.xml"/>
  <compiler autolimits="true"/>
  <!-- discrete integrator: required by 1D flex elasticity in MuJoCo 4; timestep [s] -->
  <option timestep="0.0029" integrator="discrete" solver="Newton" cone="elliptic" impratio="10"
          gravity="0 0 -9.81"/>
  <worldbody>
    <!-- the feeder: moved kinematically down at the injection speed v; held vertices are tied to it.
         Its own geom has no collisions; mass [kg] is large against the rod's. -->
    <body name="feeder" pos="0 0 0" gravcomp="1">
      <joint name="feeder_z" type="slide" axis="0 0 1"/>
      <geom name="feeder" type="sphere" size="0.002" mass="1" contype="0" conaffinity="0" rgba="1 0.3 0.3 1"/>
    </body>
    <site name="nozzle" pos="0 0 0.05" size="0.003" rgba="1 0 0 1"/>
    <!-- the rod: radius r0 [m]; mass [kg] = rho pi r0^2 dl N (MuJoCo splits it evenly over the N vertices) -->
    <flexcomp name="rod" type="direct" dim="1" radius="0.0016" mass="0.000973" rgba="0.2 0.4 0.9 1"
      point="0 0 0.0100  0 0 0.0125  0 0 0.0150  0 0 0.0175  0 0 0.0200  0 0 0.0225  0 0 0.0250  0 0 0.0275
             0 0 0.0300  0 0 0.0325  0 0 0.0350  0 0 0.0375  0 0 0.0400  0 0 0.0425  0 0 0.0450  0 0 0.0475
             0 0 0.0500  0 0 0.0525  0 0 0.0550  0 0 0.0575  0 0 0.0600  0 0 0.0625  0 0 0.0650  0 0 0.0675
             0 0 0.0700  0 0 0.0725  0 0 0.0750  0 0 0.0775  0 0 0.0800  0 0 0.0825  0 0 0.0850  0 0 0.0875
             0 0 0.0900  0 0 0.0925  0 0 0.0950  0 0 0.0975  0 0 0.1000  0 0 0.1025  0 0 0.1050  0 0 0.1075
             0 0 0.1100">
      <!-- rod-belt contact: solref = (2 * timestep [s], damping ratio 1), stiff solimp (with the elliptic cone and
           impratio 10 it limits the creep of static friction); no self-collision (as in the DER) -->
      <contact condim="6" friction="0.5 0.0008 0.0008" solref="0.0058 1" solimp="0.99 0.999 0.0001"
               selfcollide="none"/>
      <!-- inextensibility: direct stiffness solref (-k [1/s^2], -2 sqrt(k) [1/s]) -->
      <edge equality="true" solref="-1e9 -63246" solimp="0.99 0.999 0.0001"/>
      <!-- E [Pa]; shear G = E / (2 (1 + nu)) [Pa] given explicitly because MuJoCo needs nu < 0.5 -->
      <elasticity young="1.3e6" poisson="0" shear="433333.3"/>
    </flexcomp>
  </worldbody>
</mujoco>
