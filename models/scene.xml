<!-- coilbench shared scene: the belt plane, lights and a top camera.  Units: SI (m, kg, s).
     Included by every template; coilbench.mujoco.build inlines it when it generates a model.
     The belt is a fixed plane whose surface moves: surfacevel = (vb, 0, 0) [m/s] along +x
     (a conveyor with nothing moving, as in MuJoCo's model/surfacevel/treadmill.xml). -->
<mujoco>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.7 0.7 0.75"
             width="512" height="512"/>
    <material name="belt" texture="grid" texrepeat="40 40" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 2" dir="0 0 -1" directional="true"/>
    <!-- belt: half-size 2 m x 2 m [m]; condim 6 with rolling friction so a lying rod is carried, not rolled -->
    <geom name="belt" type="plane" size="2 2 0.01" material="belt" surfacevel="0.02 0 0 0 0 0"
          condim="6" friction="0.5 0.0008 0.0008"/>
    <!-- looks straight down at the belt near the nozzle (x = y = 0) -->
    <camera name="top" pos="0 0 1.0" xyaxes="1 0 0 0 1 0" fovy="30"/>
  </worldbody>
</mujoco>
