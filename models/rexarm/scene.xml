<!--
  The rexarm work cell: the arm on a 608 x 608 mm white board, overhead lights, and the
  mount point of the overhead Kinect. World frame: origin on the base axis at the board
  surface, x right, y towards the top of the camera image, z up.
-->
<mujoco model="rexarm scene">
  <include file="rexarm.xml"/>

  <compiler angle="degree" eulerseq="zyx" autolimits="true"/>
  <!-- 1 ms step: the servo model updates its setpoint once per step, as the firmware's 1 kHz
       loop would; implicitfast integrates the stiff joint damping stably. Elliptic cones with
       a high impratio are MuJoCo's recommendation for stable grasps. No noslip pass: it nearly
       doubled each step's cost, and without it the grip slip at full speed and an 8-high
       stack's creep over 60 s are unchanged (bench/model_checks.py prints all three).
       Sleep: a block at rest (every velocity under opt.sleep_tolerance) is left out of each step
       until something awake touches it, with its contacts; the actuated arm never sleeps. -->
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag sleep="enable"/>
  </option>
  <size memory="8M"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <!-- No shadow maps and no multisampling: a 640 x 480 frame renders in a few ms on a CPU. -->
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <default>
    <default class="world">
      <geom contype="1" conaffinity="3" condim="3" friction="0.5 0.005 0.0001"/>
    </default>
  </default>

  <asset>
    <!-- The board with four AprilTag 36h11 fiducials (assets/make_textures.py). The texture's
         colours are the real board's median RGB; rgba scales them for this lighting. -->
    <texture name="board" type="2d" file="assets/board.png"/>
    <material name="board_white" texture="board" rgba="1 1 1 1"/>
    <material name="table" rgba="0.35 0.3 0.26 1"/>
  </asset>

  <worldbody>
    <light name="overhead" pos="0 0 2.0" dir="0 0 -1" directional="true" diffuse="0.55 0.55 0.55" castshadow="false"/>
    <light name="lab_left" pos="-1.0 0.5 2.2" dir="0.4 -0.2 -1" directional="true" diffuse="0.25 0.25 0.25" castshadow="false"/>
    <!-- The table top (10 mm below the board surface) and the board itself. -->
    <geom name="table" class="world" type="plane" size="1.0 1.0 0.05" pos="0 0 -0.01" material="table"/>
    <geom name="work_board" class="world" type="box" size="0.304 0.304 0.005" pos="0 0 -0.005" material="board_white"/>
    <!-- Kinect v1, 0.93 m above the board looking down, tilted 2.6 deg (REFERENCE.md section 4).
         Camera frames: MuJoCo convention (looks along -z, image up = +y). Image up = world +y.
         RGB: seed intrinsics fx 526, fy 527, cx 300, cy 274 (principalpixel = centre - c).
         IR: 25 mm along the baseline (+x), 58.5 x 45.6 deg field of view -> f = 571 px; its
         principal point is 14 px low so registration needs a vertical shift, as the real
         device's ~40 px. The IR projector sits 75 mm from the IR camera along -x (no camera
         needed: rexarm_sim/camera/kinect.py computes its shadows along image rows). -->
    <body name="kinect" pos="0 0 0.93" euler="0 0 2.6">
      <site name="kinect_mount" size="0.01" group="4"/>
      <camera name="kinect_rgb" pos="0 0 0" resolution="640 480" focalpixel="526 527" principalpixel="20 -34" sensorsize="0.0064 0.0048"/>
      <camera name="kinect_ir" pos="0.025 0 0" resolution="640 480" focalpixel="571 571" principalpixel="0 -14" sensorsize="0.0064 0.0048"/>
    </body>
  </worldbody>
</mujoco>
