#version 450 core
// GPU skinning, pass 2: area-weighted vertex normals of the skinned surface, the sum of the cross
// products of the vertex's triangles (in ascending order, as on the CPU), normalised.
layout(local_size_x = 64) in;
layout(std430, binding = 0) buffer Vertices { float vertex[]; };             // positions from pass 1
layout(std430, binding = 6) readonly buffer Triangles { uint corner[]; };    // the index buffer
layout(std430, binding = 7) readonly buffer TriBegin { uint tri_begin[]; };  // CSR offsets, vertices + 1
layout(std430, binding = 8) readonly buffer TriList { uint tri_list[]; };    // each vertex's triangles
uniform uint vertex_count;
vec3 position(uint i) { return vec3(vertex[6u * i], vertex[6u * i + 1u], vertex[6u * i + 2u]); }
void main() {
  uint v = gl_GlobalInvocationID.x;
  if (v >= vertex_count) return;
  vec3 n = vec3(0.0);
  for (uint a = tri_begin[v]; a < tri_begin[v + 1u]; ++a) {
    uint t = tri_list[a];
    vec3 p0 = position(corner[3u * t]), p1 = position(corner[3u * t + 1u]), p2 = position(corner[3u * t + 2u]);
    n += cross(p1 - p0, p2 - p0);
  }
  float len = length(n);
  if (len > 0.0) n /= len;
  vertex[6u * v + 3u] = n.x;
  vertex[6u * v + 4u] = n.y;
  vertex[6u * v + 5u] = n.z;
}
