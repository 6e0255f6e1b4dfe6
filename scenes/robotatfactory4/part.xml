<?xml version="1.0" ?>
<!--
  A blue part (RFID tag 03): a box on four small sphere feet, with a steel plate for the AGV's
  solenoid and the RFID tag on its -y side.
  Part frame: origin on the floor under the box centre, z up.
  The plate's mass moves the body origin to the common centre of mass.
-->
<robot>
  <defines>
    <const name='part_size_x' value='0.09'/>
    <const name='part_size_y' value='0.06'/>
    <const name='part_size_z' value='0.06'/>
    <const name='foot_radius' value='0.005'/>
    <const name='foot_mu' value='0.01'/>
    <const name='foot_x' value='part_size_x / 2 - foot_radius'/>
    <const name='foot_y' value='part_size_y / 2 - foot_radius'/>
    <const name='side_plate_thickness' value='0.005'/>
  </defines>

  <solids>
    <cuboid>
      <ID value='part_body'/>
      <mass value='0.2'/>
      <size x='part_size_x' y='part_size_y' z='part_size_z'/>
      <pos x='0' y='0' z='foot_radius + part_size_z / 2'/>
      <rot_deg x='0' y='0' z='0'/>
      <color_rgb r='0' g='0' b='80'/>
    </cuboid>
  </solids>

  <!-- Shell positions are in the body frame: the box centre until the massive plate moves
       the origin to the centre of mass; the tag after it counts from the new origin -->
  <shells>
    <sphere>
      <ID value='foot_0'/>
      <pos x='-foot_x' y='-foot_y' z='-part_size_z / 2'/>
      <radius value='foot_radius'/>
      <surface mu='foot_mu' softness='0.1'/>
    </sphere>

    <sphere>
      <ID value='foot_1'/>
      <pos x='-foot_x' y='foot_y' z='-part_size_z / 2'/>
      <radius value='foot_radius'/>
      <surface mu='foot_mu' softness='0.1'/>
    </sphere>

    <sphere>
      <ID value='foot_2'/>
      <pos x='foot_x' y='-foot_y' z='-part_size_z / 2'/>
      <radius value='foot_radius'/>
      <surface mu='foot_mu' softness='0.1'/>
    </sphere>

    <sphere>
      <ID value='foot_3'/>
      <pos x='foot_x' y='foot_y' z='-part_size_z / 2'/>
      <radius value='foot_radius'/>
      <surface mu='foot_mu' softness='0.1'/>
    </sphere>

    <!-- Steel plate: what the solenoid attracts -->
    <cuboid>
      <ID value='Plate'/>
      <mass value='0.01'/>
      <size x='0.080' y='side_plate_thickness' z='0.023'/>
      <pos x='0' y='-part_size_y / 2' z='-0.015'/>
      <rot_deg x='0' y='0' z='0'/>
      <color_rgb r='192' g='192' b='192'/>
      <ferromagnetic/>
    </cuboid>

    <!-- RFID tag: an RFID sensor reads the shell ID as the value 3 -->
    <cuboid>
      <ID value='03'/>
      <size x='0.060' y='side_plate_thickness' z='0.023'/>
      <pos x='0' y='-part_size_y / 2' z='0.015'/>
      <rot_deg x='0' y='0' z='0'/>
      <color_rgb r='92' g='92' b='92'/>
      <rfidtag/>
    </cuboid>
  </shells>
</robot>
