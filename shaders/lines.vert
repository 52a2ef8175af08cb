#version 450 core
// Debug view: lines (occupied grid cells, the force arrow) in one colour.
layout(location = 0) in vec3 position;
uniform mat4 view_projection;
void main() { gl_Position = view_projection * vec4(position, 1.0); }
