<?xml version="1.0" ?>
<!--
  The field mat: a 1 mm white plate whose top (z = 0.001) carries the floor texture.
  SimTwo maps the texture object-linearly (s = scale * y + 0.5, t = 0.5 - scale * x), so with
  scale 0.595 one copy of field.png spans 1/0.595 = 1.681 m centred on the field; the floor
  markers are part of that image.
-->
<obstacles>
  <defines>
    <const name='field_x' value='1.680'/>
    <const name='field_y' value='1.180'/>
    <const name='field_height' value='0.001'/>
  </defines>

  <cuboid>
    <ID value='floor'/>
    <size x='field_x' y='field_y' z='field_height'/>
    <pos x='0' y='0' z='field_height / 2'/>
    <rot_deg x='0' y='0' z='0'/>
    <color_rgb r='255' g='255' b='255'/>
    <texture name='field.png' scale='0.595'/>
  </cuboid>
</obstacles>
