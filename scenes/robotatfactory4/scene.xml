<?xml version="1.0" ?>
<!--
  RobotAtFactory 4.0 competition field for SimTwo (same layout as SimTwo's RobotFactoryPro2022).

  World frame: origin at the field centre, x along the 1.68 m side, y along the 1.18 m side,
  z up. Lengths in metres, angles in degrees.

  Constants used by several files are defined here; SimTwo's obstacle and robot files see every
  constant defined above them in this file. Textures are written by scenes/factory_textures.py.
-->
<scene>
  <defines>
    <!-- Walls of the warehouses and machines -->
    <const name='base_height' value='0.002'/>
    <const name='wall_height' value='0.065'/>
    <const name='wall_thickness' value='0.02'/>
    <const name='cell_x' value='0.15'/>
    <const name='cell_y' value='0.08'/>

    <!-- Wall markers: white plates on the upper (marker support) walls -->
    <const name='marker_size' value='0.055'/>
    <const name='marker_thickness' value='0.001'/>
    <const name='marker_z' value='base_height + 1.5 * wall_height'/>

    <!-- Group positions: incoming warehouse at (-x, +y), outgoing at (+x, -y);
         machine A at (-x, -y), machine B at (+x, +y) -->
    <const name='warehouse_pos_x' value='0.47'/>
    <const name='warehouse_pos_y' value='0.54'/>
    <const name='machine_pos_x' value='0.695 / 2'/>
    <const name='machine_pos_y' value='0.075'/>

    <!-- Parts start with their feet 1.1 mm above the field top (z = 0.001) -->
    <const name='part_pos_z' value='0.0021'/>
  </defines>

  <obstacle>
    <ID name='field_'/>
    <pos x='0' y='0' z='0'/>
    <body file='field.xml'/>
  </obstacle>

  <!-- Robot 0: the AGV, facing +y -->
  <robot>
    <ID name='AGV'/>
    <pos x='-0.725' y='-0.4' z='0'/>
    <rot_deg x='0' y='0' z='90'/>
    <body file='agv.xml'/>
  </robot>

  <obstacle>
    <ID name='warehouse_in_'/>
    <pos x='-warehouse_pos_x' y='warehouse_pos_y' z='0'/>
    <rot_deg x='0' y='0' z='0'/>
    <body file='warehouse_in.xml'/>
  </obstacle>

  <!-- The outgoing warehouse is the incoming one turned half a turn about the field centre -->
  <obstacle>
    <ID name='warehouse_out_'/>
    <pos x='warehouse_pos_x' y='-warehouse_pos_y' z='0'/>
    <rot_deg x='0' y='0' z='180'/>
    <body file='warehouse_out.xml'/>
  </obstacle>

  <!-- Machines: back wall along world y, cells on both sides -->
  <obstacle>
    <ID name='machine_a_'/>
    <pos x='-machine_pos_x' y='-machine_pos_y' z='0'/>
    <rot_deg x='0' y='0' z='-90'/>
    <body file='machine_a.xml'/>
  </obstacle>

  <obstacle>
    <ID name='machine_b_'/>
    <pos x='machine_pos_x' y='machine_pos_y' z='0'/>
    <rot_deg x='0' y='0' z='-90'/>
    <body file='machine_b.xml'/>
  </obstacle>

  <!-- Robots 1 to 4: parts. Three in the incoming warehouse cells (5 mm off the cell centres),
       one in machine A's cell on the +x side of its back wall -->
  <robot>
    <ID name='Part1'/>
    <pos x='-warehouse_pos_x - 1.5 * cell_x + 0.005' y='warehouse_pos_y - 0.005' z='part_pos_z'/>
    <rot_deg x='0' y='0' z='0'/>
    <body file='part.xml'/>
  </robot>

  <robot>
    <ID name='Part2'/>
    <pos x='-warehouse_pos_x - 0.5 * cell_x + 0.005' y='warehouse_pos_y - 0.005' z='part_pos_z'/>
    <rot_deg x='0' y='0' z='0'/>
    <body file='part.xml'/>
  </robot>

  <robot>
    <ID name='Part3'/>
    <pos x='-warehouse_pos_x + 0.5 * cell_x - 0.005' y='warehouse_pos_y - 0.005' z='part_pos_z'/>
    <rot_deg x='0' y='0' z='0'/>
    <body file='part.xml'/>
  </robot>

  <robot>
    <ID name='Part4'/>
    <pos x='-machine_pos_x + 0.045' y='0' z='part_pos_z'/>
    <rot_deg x='0' y='0' z='90'/>
    <body file='part.xml'/>
  </robot>
</scene>
