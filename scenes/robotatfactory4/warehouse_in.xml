<?xml version="1.0" ?>
<!--
  Incoming warehouse, placed by scene.xml at (-warehouse_pos_x, warehouse_pos_y), not rotated.
  Four cells cell_x wide side by side along local x, open towards local -y (the field); the
  back wall and, on top of it, the marker support wall close them at local +y.
  Constants come from scene.xml.

  Wall markers 50 to 53 (from -x to +x) lie on the field-side face of the marker support.
  rot_deg x=90 turns the plate's +z face, which shows the texture un-mirrored, towards local -y.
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

  <!-- Wall markers, one per cell -->
  <cuboid>
    <ID value='marker_50'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='-1.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_50.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_51'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='-0.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_51.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_52'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='0.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_52.png' scale='1 / marker_size'/>
  </cuboid>

  <cuboid>
    <ID value='marker_53'/>
    <size x='marker_size' y='marker_size' z='marker_thickness'/>
    <pos x='1.5 * cell_x' y='cell_y / 2 - wall_thickness / 2 - marker_thickness / 2' z='marker_z'/>
    <rot_deg x='90' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='aruco_5x5_1000_53.png' scale='1 / marker_size'/>
  </cuboid>
</obstacles>
