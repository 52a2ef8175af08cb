// Fuzz harness: the mesh loader (assimp behind src/organ/mesh_io.cpp). The first byte picks the
// format by file name (STL, OBJ, PLY, OFF); the rest is the file. A mesh is returned with every
// triangle's indices in range, or an error.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "fuzz_input.h"
#include "lapsph/organ/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kNames[] = {"in.stl", "in.obj", "in.ply", "in.off"};
  const std::string path = lapsph::fuzz::write_input(kNames[data[0] % 4], data + 1, size - 1);
  auto mesh = lapsph::read_mesh(path, 0.001);
  if (mesh) {
    for (const auto& t : mesh->triangles)
      for (int k = 0; k < 3; ++k)
        if (t[k] < 0 || static_cast<std::size_t>(t[k]) >= mesh->vertices.size()) std::abort();  // a broken mesh escaped
  } else {
    (void)mesh.error().what();
  }
  return 0;
}
