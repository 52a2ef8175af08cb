#version 450 core
in float scalar;
uniform vec4 flat_color;   // alpha 1: this colour (contact points); alpha 0: the colour map
out vec4 color;
// a blue-white-red map: 0 blue (no strain), 0.5 white, 1 red (the scale's maximum)
vec3 colormap(float s) {
  return s < 0.5 ? mix(vec3(0.1, 0.3, 0.9), vec3(1.0), 2.0 * s) : mix(vec3(1.0), vec3(0.9, 0.1, 0.1), 2.0 * s - 1.0);
}
void main() {
  vec2 c = 2.0 * gl_PointCoord - 1.0;
  float r2 = dot(c, c);
  if (r2 > 1.0) discard;
  float shade = sqrt(1.0 - r2);   // a lit sphere seen head-on
  vec3 base = flat_color.a > 0.5 ? flat_color.rgb : colormap(clamp(scalar, 0.0, 1.0));
  color = vec4(base * (0.35 + 0.65 * shade), 1.0);
}
