#version 450 core
// GPU skinning, pass 1: x_v = X_v + sum_j w_vj (A_j X_v + a_j), one invocation per surface vertex, with
// A_j = F_j - I and a_j = u_j - A_j X_j: sum_j w_vj (x_j + F_j (X_v - X_j)) (order 1); A_j = 0 gives the
// paper's eq. 12, x_v = X_v + sum_j w_vj u_j.
// Writes the positions into the vertex buffer the draw reads (6 floats a vertex: position, normal).
layout(local_size_x = 64) in;
layout(std430, binding = 0) writeonly buffer Vertices { float vertex[]; };
layout(std430, binding = 1) readonly buffer Rest { vec4 rest[]; };            // X_v
layout(std430, binding = 2) readonly buffer Begin { uint begin[]; };          // CSR offsets, vertices + 1
layout(std430, binding = 3) readonly buffer Particle { uint particle[]; };    // j
layout(std430, binding = 4) readonly buffer Weight { float weight[]; };       // w_vj, summing to 1
layout(std430, binding = 5) readonly buffer Affine { vec4 affine[]; };       // 3 rows a particle: (A_j row k | a_j,k), this frame
uniform uint vertex_count;
void main() {
  uint v = gl_GlobalInvocationID.x;
  if (v >= vertex_count) return;
  const vec4 X = vec4(rest[v].xyz, 1.0);
  vec3 u = vec3(0.0);
  for (uint a = begin[v]; a < begin[v + 1u]; ++a) {
    const uint j = 3u * particle[a];
    u += weight[a] * vec3(dot(affine[j], X), dot(affine[j + 1u], X), dot(affine[j + 2u], X));
  }
  vec3 x = rest[v].xyz + u;
  vertex[6u * v] = x.x;
  vertex[6u * v + 1u] = x.y;
  vertex[6u * v + 2u] = x.z;
}
