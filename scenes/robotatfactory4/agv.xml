<?xml version="1.0" ?>
<!--
  The competition AGV: a differential-drive plate with two wheels, a slide pad at the back,
  a solenoid at the front and the robot camera on a mast.
  Robot frame: x forward, y left, z up, origin on the floor under the wheel axle.
  The first solid (BasePlate) is the main body. The slide pad's mass moves the main body's
  origin to the common centre of mass; sensor positions below are relative to that origin.
-->
<robot>
  <defines>
    <!-- Base plate -->
    <const name='plate_length' value='0.14'/>
    <const name='plate_width' value='0.105'/>
    <const name='plate_thickness' value='0.003'/>
    <const name='plate_top' value='0.018'/>
    <const name='plate_mass' value='1'/>

    <!-- Wheels, on a common axle under the plate centre -->
    <const name='wheel_radius' value='0.065 / 2'/>
    <const name='wheel_width' value='0.006'/>
    <const name='wheel_mass' value='0.05'/>
    <const name='wheel_clearance' value='0.015'/>
    <const name='wheel_y' value='plate_width / 2 + wheel_clearance'/>
    <const name='axle_x' value='0'/>

    <!-- Slide pad (a sphere under the back of the plate) -->
    <const name='pad_radius' value='0.008'/>
    <const name='pad_mass' value='0.02'/>

    <!-- Front tools: solenoid and micro switch, 1 cm ahead of the plate -->
    <const name='tool_x' value='plate_length / 2 + 0.01'/>

    <!-- Line sensors: five beams along the front edge, 16 mm apart -->
    <const name='line_x' value='plate_length / 2'/>
    <const name='line_spacing' value='0.016'/>
    <const name='line_beam_width' value='0.006'/>
  </defines>

  <solids>
    <cuboid>
      <ID value='BasePlate'/>
      <mass value='plate_mass'/>
      <size x='plate_length' y='plate_width' z='plate_thickness'/>
      <pos x='0' y='0' z='plate_top - plate_thickness / 2'/>
      <rot_deg x='0' y='0' z='0'/>
      <color_rgb r='200' g='200' b='200'/>
      <!-- Drawable top face for scripts; SimTwo spells the attribute heigth -->
      <canvas width='256' heigth='256'/>
    </cuboid>

    <!-- Wheel cylinders: axis along local z, turned by rot_deg x=90 onto the robot's y axis -->
    <cylinder>
      <ID value='WheelLeft'/>
      <mass value='wheel_mass'/>
      <size x='wheel_radius' y='wheel_radius' z='wheel_width'/>
      <pos x='axle_x' y='wheel_y' z='wheel_radius'/>
      <rot_deg x='90' y='0' z='0'/>
      <color_rgb r='200' g='200' b='0'/>
    </cylinder>

    <cylinder>
      <ID value='WheelRight'/>
      <mass value='wheel_mass'/>
      <size x='wheel_radius' y='wheel_radius' z='wheel_width'/>
      <pos x='axle_x' y='-wheel_y' z='wheel_radius'/>
      <rot_deg x='90' y='0' z='0'/>
      <color_rgb r='200' g='200' b='0'/>
    </cylinder>
  </solids>

  <shells>
    <!-- Robot camera, in the BasePlate frame: looks ahead and 30 degrees down -->
    <camera>
      <ID value='camera'/>
      <solid id='BasePlate'/>
      <size x='0.02' y='0.02' z='0.04'/>
      <pos x='0.05' y='0' z='0.1'/>
      <rot_deg x='120' y='0' z='90'/>
      <focal length='30'/>
      <frame decimation='4'/>
      <color_rgb r='50' g='140' b='200'/>
    </camera>

    <!-- Shell cylinder: radius = size x, length = size z, axis turned onto robot x -->
    <cylinder>
      <ID value='Solenoid'/>
      <size x='0.015' y='0.015' z='0.01'/>
      <pos x='tool_x' y='0' z='0'/>
      <rot_deg x='0' y='90' z='0'/>
      <color_rgb r='128' g='128' b='128'/>
      <surface mu='0.1'/>
    </cylinder>

    <sphere>
      <ID value='slide pad'/>
      <mass value='pad_mass'/>
      <pos x='-plate_length / 2 + 0.015' y='0' z='-pad_radius'/>
      <radius value='pad_radius'/>
      <surface mu='0.1' softness='0.1'/>
    </sphere>
  </shells>

  <articulations>
    <!-- Both wheel motors: SimTwo's DC motor model, speed PID present but off -->
    <default>
      <motor ri='6.1' li='3.4e-3' ki='0.2585' vmax='8.2' imax='3' active='1'/>
      <gear ratio='1'/>
      <friction bv='0.0012' fc='0.0169'/>
      <encoder ppr='360' mean='0' stdev='0'/>
      <controller mode='pidspeed' kp='1' ki='0' kd='0' kf='0.05' active='0' period='10'/>
      <spring k='0' zeropos='0'/>
    </default>

    <!-- Axis 0. A positive speed on both axes drives the robot forward -->
    <joint>
      <ID value='LeftAxis'/>
      <connect B1='WheelLeft' B2='BasePlate'/>
      <pos x='axle_x' y='0' z='wheel_radius'/>
      <axis x='0' y='1' z='0'/>
      <type value='Hinge'/>
    </joint>

    <!-- Axis 1 -->
    <joint>
      <ID value='RightAxis'/>
      <connect B1='WheelRight' B2='BasePlate'/>
      <pos x='axle_x' y='0' z='wheel_radius'/>
      <axis x='0' y='1' z='0'/>
      <type value='Hinge'/>
    </joint>
  </articulations>

  <sensors>
    <!-- Sensors 0 to 4: line sensors, rays down and 30 degrees back from the front edge -->
    <floorline>
      <ID value='Line0'/>
      <beam length='0.3' initial_width='line_beam_width' final_width='line_beam_width'/>
      <tag value='black'/>
      <pos x='line_x' y='2 * line_spacing' z='0.01'/>
      <rot_deg x='0' y='120' z='0'/>
      <color_rgb r='128' g='0' b='0'/>
    </floorline>

    <floorline>
      <ID value='Line1'/>
      <beam length='0.3' initial_width='line_beam_width' final_width='line_beam_width'/>
      <tag value='black'/>
      <pos x='line_x' y='1 * line_spacing' z='0.01'/>
      <rot_deg x='0' y='120' z='0'/>
      <color_rgb r='128' g='0' b='0'/>
    </floorline>

    <floorline>
      <ID value='Line2'/>
      <beam length='0.3' initial_width='line_beam_width' final_width='line_beam_width'/>
      <tag value='black'/>
      <pos x='line_x' y='0' z='0.01'/>
      <rot_deg x='0' y='120' z='0'/>
      <color_rgb r='128' g='0' b='0'/>
    </floorline>

    <floorline>
      <ID value='Line3'/>
      <beam length='0.3' initial_width='line_beam_width' final_width='line_beam_width'/>
      <tag value='black'/>
      <pos x='line_x' y='-1 * line_spacing' z='0.01'/>
      <rot_deg x='0' y='120' z='0'/>
      <color_rgb r='128' g='0' b='0'/>
    </floorline>

    <floorline>
      <ID value='Line4'/>
      <beam length='0.3' initial_width='line_beam_width' final_width='line_beam_width'/>
      <tag value='black'/>
      <pos x='line_x' y='-2 * line_spacing' z='0.01'/>
      <rot_deg x='0' y='120' z='0'/>
      <color_rgb r='128' g='0' b='0'/>
    </floorline>

    <!-- Sensor 5: the solenoid, pulls ferromagnetic parts ahead of the robot -->
    <solenoid>
      <ID value='solenoid1'/>
      <beam length='0.02' initial_width='0.011' final_width='0.011'/>
      <pos x='tool_x' y='0' z='0'/>
      <rot_deg x='0' y='0' z='0'/>
      <tag value='00'/>
      <force fmax='10' k2='0.5'/>
      <color_rgb r='0' g='255' b='0'/>
    </solenoid>

    <!-- Sensor 6: micro switch, a 1 cm distance ray ahead -->
    <IRSharp>
      <ID value='MicroSwitch'/>
      <beam length='0.01' initial_width='0.004' final_width='0.004'/>
      <pos x='tool_x' y='-0.0165' z='0.007'/>
      <rot_deg x='0' y='0' z='0'/>
      <color_rgb r='0' g='0' b='200'/>
    </IRSharp>
  </sensors>
</robot>
