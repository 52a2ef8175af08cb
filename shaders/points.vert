#version 450 core
// Debug views: physics particles as point sprites, coloured by a scalar (strain) through a colour map,
// or in one colour (contact points).
layout(location = 0) in vec3 position;
layout(location = 1) in float value;   // in [0, 1]
uniform mat4 view_projection;
uniform float point_size;              // pixels at 1 m
out float scalar;
void main() {
  gl_Position = view_projection * vec4(position, 1.0);
  gl_PointSize = clamp(point_size / max(gl_Position.w, 1e-3), 2.0, 64.0);
  scalar = value;
}
