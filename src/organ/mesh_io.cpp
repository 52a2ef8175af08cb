// Surface meshes from files (STL, OBJ, PLY, glTF, ... via assimp). assimp is used here and nowhere
// else. Organs and instruments may come from closed meshes: the vertices are welded by position,
// and a mesh with holes is refused with its count of boundary edges. assimp runs in a process of its
// own (run_isolated): on some hostile files it aborts or loops, and that must not take lapsph down.
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <vector>

#include "lapsph/organ/isolate.h"
#include "lapsph/organ/mesh.h"

namespace lapsph {

MeshEdges count_edges(const TriangleMesh& mesh) {
  std::map<std::pair<std::int32_t, std::int32_t>, int> uses;
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) ++uses[{std::min(t[e], t[(e + 1) % 3]), std::max(t[e], t[(e + 1) % 3])}];
  MeshEdges c;
  for (const auto& [edge, n] : uses) {
    if (n == 1) ++c.boundary;
    else if (n > 2) ++c.non_manifold;
  }
  return c;
}

namespace {

// What assimp read: every mesh's vertices (as assimp holds them, in float) and its triangles, by
// index into all the vertices.
struct Imported {
  std::vector<std::array<float, 3>> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

// assimp's part, run in the child process: only the import and a copy of what it made
Expected<std::string> import_with_assimp(const std::string& path) {
  Assimp::Importer importer;
  // vertices are welded below by position alone: per-face normals (STL) would keep assimp's apart
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS, aiComponent_NORMALS | aiComponent_TEXCOORDS | aiComponent_COLORS |
                                                          aiComponent_TANGENTS_AND_BITANGENTS);
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_RemoveComponent | aiProcess_PreTransformVertices);
  if (!scene || !scene->mRootNode) return bad_input(path, "", std::string("not a readable mesh: ") + importer.GetErrorString());
  Imported out;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const auto first = static_cast<std::uint32_t>(out.vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) out.vertices.push_back({mesh->mVertices[v].x, mesh->mVertices[v].y, mesh->mVertices[v].z});
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      if (face.mIndices[0] >= mesh->mNumVertices || face.mIndices[1] >= mesh->mNumVertices || face.mIndices[2] >= mesh->mNumVertices)
        return bad_input(path, "", "a face refers to a vertex the mesh does not have");
      out.triangles.push_back({first + face.mIndices[0], first + face.mIndices[1], first + face.mIndices[2]});
    }
  }
  ByteWriter w;
  w.put_vector(out.vertices);
  w.put_vector(out.triangles);
  return w.bytes;
}

// A binary STL says how many triangles it holds (a uint32 after its 80-byte header), and each
// takes 50 bytes: a count the file does not hold is refused by name, before any decoder sizes a
// buffer from it. A file that starts "solid" and does not match is ASCII, left to assimp.
std::optional<Error> check_binary_stl(const std::string& path, std::uint64_t bytes) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext != ".stl" || bytes < 84) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  char head[84];
  if (!in.read(head, sizeof head)) return std::nullopt;
  std::uint32_t count = 0;
  std::memcpy(&count, head + 80, sizeof count);
  const std::uint64_t claimed = 84 + 50 * std::uint64_t{count};
  if (claimed == bytes || std::memcmp(head, "solid", 5) == 0) return std::nullopt;
  return bad_input(path, "triangle count",
                   "the binary STL header claims " + std::to_string(count) + " triangles (" + std::to_string(claimed) + " bytes), but the file holds " +
                       std::to_string(bytes) + " bytes");
}

// A PLY header says how many of each element the file holds and what each is made of; assimp
// reserves that many before it reads them (a 250-byte file claiming 2e9 vertices took 5 s and
// 1.8 GB of the decoder's process). Each element needs at least its properties' bytes (binary: the
// scalars' sizes and the lists' counts; ASCII: a digit and a separator each), and a count the
// rest of the file cannot hold is refused by the element's name. The header must be the format's
// own: assimp reads a malformed one its own way (a fuzzed header's garbled element line made it
// reserve 80 GB), so a line that is not a PLY header line is refused by its number.
std::optional<Error> check_ply_counts(const std::string& path, std::uint64_t bytes) {
  std::ifstream in(path, std::ios::binary);
  std::string head(static_cast<std::size_t>(std::min<std::uint64_t>(bytes, 65536)), '\0');
  // a PLY file's first line is "ply" (a binary STL's 80-byte header may start with anything)
  if (!in.read(head.data(), static_cast<std::streamsize>(head.size())) || !(head.starts_with("ply\n") || head.starts_with("ply\r\n")))
    return std::nullopt;
  const std::size_t end = head.find("end_header");
  if (end == std::string::npos) return std::nullopt;
  const std::size_t body = head.find('\n', end);
  if (body == std::string::npos) return std::nullopt;
  std::istringstream lines(head.substr(0, end));
  std::string line;
  bool ascii = false;
  struct Element { std::string name; std::uint64_t count = 0, bytes = 0; };
  std::vector<Element> elements;
  auto type_size = [](const std::string& t) -> std::uint64_t {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
  };
  int number = 0;
  auto malformed = [&](const std::string& why) {
    return bad_input(path, "header", "line " + std::to_string(number) + " of the PLY header, \"" + line.substr(0, 80) + "\", " + why);
  };
  while (std::getline(lines, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string key, extra;
    words >> key;
    if (number == 1) {
      if (key != "ply" || (words >> extra)) return malformed("is not \"ply\"");
    } else if (key == "format") {
      std::string f, version;
      if (!(words >> f >> version) || (words >> extra) || !(f == "ascii" || f == "binary_little_endian" || f == "binary_big_endian"))
        return malformed("is not \"format ascii|binary_little_endian|binary_big_endian VERSION\"");
      ascii = f == "ascii";
    } else if (key == "element") {
      Element e;
      std::string count;
      if (!(words >> e.name >> count) || (words >> extra) || count.empty() || count.size() > 19 ||
          !std::all_of(count.begin(), count.end(), [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)); }))
        return malformed("is not \"element NAME COUNT\"");
      e.count = std::stoull(count);
      elements.push_back(e);
    } else if (key == "property") {
      std::string type, count_type, item_type, name;
      words >> type;
      if (type == "list") words >> count_type >> item_type;
      if (!(words >> name) || (words >> extra) || elements.empty() || type_size(type == "list" ? count_type : type) == 0 ||
          (type == "list" && type_size(item_type) == 0))
        return malformed("is not \"property TYPE NAME\" or \"property list TYPE TYPE NAME\" of an element");
      elements.back().bytes += ascii ? 2 : type_size(type == "list" ? count_type : type);
    } else if (key != "comment" && key != "obj_info" && !key.empty()) {
      return malformed("is not a PLY header line");
    }
  }
  const std::uint64_t left = bytes - (body + 1);
  std::uint64_t need = 0;
  for (const Element& e : elements) {
    const std::uint64_t each = std::max<std::uint64_t>(e.bytes, 1);
    if (e.count > (left - std::min(need, left)) / each)
      return bad_input(path, "element " + e.name,
                       "the PLY header claims " + std::to_string(e.count) + " " + e.name + " elements of at least " + std::to_string(each) +
                           " bytes each, but the file holds " + std::to_string(left) + " bytes after its header");
    need += e.count * each;
  }
  return std::nullopt;
}

// An OFF file's counts line (vertices, faces, edges) is as much a claim: a vertex takes at least
// three numbers (6 bytes), a face at least its count (2 bytes).
std::optional<Error> check_off_counts(const std::string& path, std::uint64_t bytes) {
  std::ifstream in(path, std::ios::binary);
  std::string head(static_cast<std::size_t>(std::min<std::uint64_t>(bytes, 4096)), '\0');
  if (!in.read(head.data(), static_cast<std::streamsize>(head.size()))) return std::nullopt;
  std::istringstream text(head);
  std::string word;
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (!(text >> word) || word != "OFF" || ext == ".stl") return std::nullopt;
  std::string token;
  std::uint64_t counts[2] = {0, 0};
  for (std::uint64_t& c : counts) {
    while (text >> token && token[0] == '#') std::getline(text, token);  // comments
    if (token.empty() || !std::isdigit(static_cast<unsigned char>(token[0]))) return std::nullopt;
    char* stop = nullptr;
    c = std::strtoull(token.c_str(), &stop, 10);
    token.clear();
  }
  const std::uint64_t at = static_cast<std::uint64_t>(std::max<std::streamoff>(0, text.tellg()));
  const std::uint64_t left = bytes > at ? bytes - at : 0;
  if (counts[0] > left / 6 || counts[1] > (left - counts[0] * 6) / 2)
    return bad_input(path, counts[0] > left / 6 ? "vertex count" : "face count",
                     "the OFF header claims " + std::to_string(counts[0]) + " vertices and " + std::to_string(counts[1]) +
                         " faces, more than the " + std::to_string(left) + " bytes after it can hold");
  return std::nullopt;
}

}  // namespace

Expected<TriangleMesh> read_mesh(const std::string& path, double scale) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return bad_input(path, "", "no such file");
  const std::uint64_t bytes = std::filesystem::file_size(path, ec);
  for (auto check : {check_binary_stl, check_ply_counts, check_off_counts})
    if (std::optional<Error> lie = ec ? std::nullopt : check(path, bytes)) return *lie;
  Decoded sent = run_isolated(path, "assimp", decode_time_limit(ec ? 0 : bytes), [&] { return import_with_assimp(path); },
                              decode_memory_limit(ec ? 0 : bytes));
  if (!sent) return sent.error();
  Imported in;
  ByteReader r(*sent);
  if (!r.get_vector(in.vertices) || !r.get_vector(in.triangles) || !r.done())
    return internal_error(path, "the mesh did not come back whole from the assimp decoder");
  // weld by position, and drop the triangles that welding collapses
  TriangleMesh out;
  std::map<std::array<float, 3>, std::int32_t> welded;
  std::vector<std::int32_t> index(in.vertices.size());
  for (std::size_t v = 0; v < in.vertices.size(); ++v) {
    const auto& p = in.vertices[v];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) return bad_input(path, "", "the mesh has non-finite vertices");
    auto [it, fresh] = welded.try_emplace(p, static_cast<std::int32_t>(out.vertices.size()));
    if (fresh) out.vertices.push_back(scale * Vec3(p[0], p[1], p[2]));
    index[v] = it->second;
  }
  for (const auto& f : in.triangles) {
    if (f[0] >= index.size() || f[1] >= index.size() || f[2] >= index.size())
      return internal_error(path, "the assimp decoder sent a face with a vertex it did not send");
    const std::array<std::int32_t, 3> t{index[f[0]], index[f[1]], index[f[2]]};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;  // collapsed by welding
    out.triangles.push_back(t);
  }
  if (out.triangles.empty()) return bad_input(path, "", "the mesh has no triangles");
  return out;
}

Expected<TriangleMesh> read_closed_mesh(const std::string& path, double scale) {
  auto mesh = read_mesh(path, scale);
  if (!mesh) return mesh.error();
  const MeshEdges edges = count_edges(*mesh);
  if (edges.boundary || edges.non_manifold) {
    std::ostringstream s;
    s << "the mesh is not closed: " << edges.boundary << " boundary edges";
    if (edges.non_manifold) s << " and " << edges.non_manifold << " edges shared by more than two triangles";
    s << " (of " << mesh->triangles.size() << " triangles); close its holes, or use a label map";
    return bad_input(path, "", s.str());
  }
  // consistent orientation: flip faces across edges used twice in one direction, face by face
  if (mesh->open_or_inconsistent_edges() != 0) {
    std::map<std::pair<std::int32_t, std::int32_t>, std::vector<std::int32_t>> faces_on;
    for (std::size_t t = 0; t < mesh->triangles.size(); ++t)
      for (int e = 0; e < 3; ++e) {
        const auto a = mesh->triangles[t][e], b = mesh->triangles[t][(e + 1) % 3];
        faces_on[{std::min(a, b), std::max(a, b)}].push_back(static_cast<std::int32_t>(t));
      }
    std::vector<std::int8_t> seen(mesh->triangles.size(), 0);
    auto has_directed = [&](std::size_t t, std::int32_t a, std::int32_t b) {
      const auto& f = mesh->triangles[t];
      for (int e = 0; e < 3; ++e)
        if (f[e] == a && f[(e + 1) % 3] == b) return true;
      return false;
    };
    for (std::size_t start = 0; start < seen.size(); ++start) {
      if (seen[start]) continue;
      seen[start] = 1;
      std::vector<std::size_t> stack{start};
      while (!stack.empty()) {
        const std::size_t t = stack.back();
        stack.pop_back();
        for (int e = 0; e < 3; ++e) {
          const auto a = mesh->triangles[t][e], b = mesh->triangles[t][(e + 1) % 3];
          for (std::int32_t o : faces_on[{std::min(a, b), std::max(a, b)}]) {
            const auto u = static_cast<std::size_t>(o);
            if (u == t || seen[u]) continue;
            if (has_directed(u, a, b)) std::swap(mesh->triangles[u][1], mesh->triangles[u][2]);  // same direction: flip
            seen[u] = 1;
            stack.push_back(u);
          }
        }
      }
    }
  }
  if (mesh->enclosed_volume() < 0)
    for (auto& t : mesh->triangles) std::swap(t[1], t[2]);  // inward normals: turn them out
  return mesh;
}

}  // namespace lapsph
