<?xml version="1.0" ?>
<!--
  Outgoing warehouse: the same walls as warehouse_in.xml, placed by scene.xml at
  (warehouse_pos_x, -warehouse_pos_y) and turned by rot_deg z=180, so its cells open towards
  world +y (the field). Constants come from scene.xml.

  Wall markers 62 to 65 (from world +x to -x). SimTwo composes an obstacle's world rotation as
  R_local * R_group (not R_group * R_local), so the group's half turn does not carry a local
  rot_deg x=90 round: the plate's +z face would stay pointing at world -y, into the wall, and the
  field would see the mirrored -z face. rot_deg x=-90 instead gives
  Rx(-90) * Rz(180) = Rz(180) * Rx(90): +z face towards world +y, texture right along world +z
  and texture up along world +x, i.e. the half-turned copy of markers 50 to 53.
  The texture scale 1/marker_size stretches one whole 7 x 7-cell marker over the 55 mm plate.
-->
<obstacles>
  <!-- Side walls at the cell boundaries -->
  <cuboid>
    <ID value='side_wall_0'/>
    <size x='wall_thickness' y='cell_y' z='wall_height'/>
    <pos x='-2 * cell_x' y='0' z='wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='side_wall_1'/>
    <size x='wall_thickness' y='cell_y' z='wall_height'/>
    <pos x='-1 * cell_x' y='0' z='wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='side_wall_2'/>
    <size x='wall_thickness' y='cell_y' z='wall_height'/>
    <pos x='0' y='0' z='wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='side_wall_3'/>
    <size x='wall_thickness' y='cell_y' z='wall_height'/>
    <pos x='1 * cell_x' y='0' z='wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='side_wall_4'/>
    <size x='wall_thickness' y='cell_y' z='wall_height'/>
    <pos x='2 * cell_x' y='0' z='wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <!-- Back wall and the marker support above it -->
  <cuboid>
    <ID value='back_wall'/>
    <size x='4 * cell_x + wall_thickness' y='wall_thickness' z='wall_height'/>
    <pos x='0' y='cell_y / 2' z='base_height + wall_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <cuboid>
    <ID value='marker_support'/>
    <size x='4 * cell_x + wall_thickness' y='wall_thickness' z='wall_height'/>
    <pos x='0' y='cell_y / 2' z='marker_z'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='30' g='144' b='255'/>
  </cuboid>

  <!-- Wall markers, one per cell, turned to face the field (see above) -->
  <cuboid>
    <ID value='marker_62'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='-1.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='-90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_62.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_63'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='-0.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='-90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_63.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_64'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='0.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='-90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_64.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_65'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='1.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='-90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_65.png' scale='1 / marker_size'/>
  </cuboid>
</obstacles>
