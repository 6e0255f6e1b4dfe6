<?xml version="1.0" ?>
<!--
  Machine B, placed by scene.xml at (machine_pos_x, machine_pos_y) with rot_deg z=-90
  (local x runs along world -y, local y along world +x). A back wall along local x with three
  side walls across it makes four cells, cell_x wide and cell_y deep, two on each side of the
  back wall. Constants come from scene.xml.

  Wall markers 54, 55 (world +x face of the marker support) and 58, 59 (world -x face).
  SimTwo composes an obstacle's world rotation as R_local * R_group: rot_deg y=90 gives
  Ry(90) * Rz(-90), +z face towards world +x; rot_deg y=90 z=180 gives Rz(180) * Ry(90) * Rz(-90),
  +z face towards world -x. Either way the plate lies flat on the support and its un-mirrored
  +z face looks out into the field.
  The texture scale 1/marker_size stretches one whole 7 x 7-cell marker over the 55 mm plate.
-->
<obstacles>
  <!-- Side walls at the cell boundaries -->
  <cuboid>
    <ID value='side_wall_0'/>
    <size x='wall_thickness' y='2 * cell_y + wall_thickness' z='wall_height'/>
    <pos x='-1 * cell_x' y='0' z='base_height + wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='side_wall_1'/>
    <size x='wall_thickness' y='2 * cell_y + wall_thickness' z='wall_height'/>
    <pos x='0' y='0' z='base_height + wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='side_wall_2'/>
    <size x='wall_thickness' y='2 * cell_y + wall_thickness' z='wall_height'/>
    <pos x='1 * cell_x' y='0' z='base_height + wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <!-- Back wall and the marker support above it -->
  <cuboid>
    <ID value='back_wall'/>
    <size x='2 * cell_x' y='wall_thickness' z='wall_height'/>
    <pos x='0' y='0' z='base_height + wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='marker_support'/>
    <size x='2 * cell_x + wall_thickness' y='wall_thickness' z='wall_height'/>
    <pos x='0' y='0' z='marker_z'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <!-- Wall markers on the local +y face (world +x) -->
  <cuboid>
    <ID value='marker_54'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='0.5 * cell_x' y='wall_thickness / 2 + marker_thickness / 2' z='marker_z'/>
    <rot_deg x='0' y='90' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_54.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_55'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='-0.5 * cell_x' y='wall_thickness / 2 + marker_thickness / 2' z='marker_z'/>
    <rot_deg x='0' y='90' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_55.png' scale='1 / marker_size'/>
  </cuboid>

  <!-- Wall markers on the local -y face (world -x) -->
  <cuboid>
    <ID value='marker_58'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='0.5 * cell_x' y='-wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='0' y='90' z='180'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_58.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_59'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='-0.5 * cell_x' y='-wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='0' y='90' z='180'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_59.png' scale='1 / marker_size'/>
  </cuboid>
</obstacles>
