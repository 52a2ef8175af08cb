#version 450 core
// A wet tissue look: Lambert plus a tight, bright Blinn-Phong highlight and a Schlick Fresnel rim,
// lit by the light at the laparoscope's tip with an inverse-square falloff (paper Sec. 4, display).
in vec3 world_position;
in vec3 world_normal;
uniform vec3 base_color;
uniform vec3 light_position;   // m, the scope tip
uniform vec3 eye_position;     // m
uniform float light_range;     // m: the distance at which the light has fallen to half
uniform float specular;        // highlight strength (wet tissue about 0.6, steel about 0.9)
uniform float shininess;       // Blinn-Phong exponent
out vec4 color;
void main() {
  vec3 n = normalize(world_normal);
  vec3 to_light = light_position - world_position;
  float d = length(to_light);
  vec3 l = to_light / max(d, 1e-6);
  vec3 v = normalize(eye_position - world_position);
  if (dot(n, v) < 0.0) n = -n;   // back faces of open instrument parts
  float falloff = 1.0 / (1.0 + (d / light_range) * (d / light_range));
  float diffuse = max(dot(n, l), 0.0);
  vec3 h = normalize(l + v);
  float highlight = pow(max(dot(n, h), 0.0), shininess);
  float fresnel = 0.04 + 0.96 * pow(1.0 - max(dot(n, v), 0.0), 5.0);
  vec3 lit = base_color * (0.08 + 0.92 * diffuse * falloff) + vec3(specular * highlight * falloff) + 0.15 * fresnel * base_color * falloff;
  color = vec4(pow(clamp(lit, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
