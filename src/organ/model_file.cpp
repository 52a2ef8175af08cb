// Prepared-organ model files (.lapm) and the content-hash cache.
//
// Layout, little endian, sections in this order:
//   "LAPSPH-ORGAN\n" (13 bytes), u32 format version
//   recipe, source digest        (u64 length, bytes)
//   i64 organ voxels, f64 organ volume (m^3), f64 spacing (m), f64 skin support h (m)
//   points                       (u64 n, n x 3 f64, m) and volumes (n f64, m^3)
//   surface                      (u64 v, v x 3 f64; u64 t, t x 3 i32)
//   skin weights                 (u64 v+1 offsets i32; u64 nnz, nnz i32 particles, nnz f64 weights; i32 fallbacks)
//   u64 FNV-1a checksum of every byte before it
// A reader checks each count against the bytes left, every index against its range, and the
// checksum, so a truncated or corrupt file is refused by section instead of read as garbage.
#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "lapsph/engine/hash.h"
#include "lapsph/organ/prepare.h"

namespace lapsph {
namespace {

constexpr char kMagic[] = "LAPSPH-ORGAN\n";
constexpr std::size_t kMagicBytes = sizeof kMagic - 1;
constexpr std::uintmax_t kMaxModelBytes = std::uintmax_t{4} << 30;  // read_prepared refuses larger files
constexpr std::uint32_t kFormatVersion = 1;
// The cache key's algorithm version: bumped when prepare_organ gives other output for the same
// recipe (2: decimation keeps tetrahedra whole), so no stale cache entry is reused.
constexpr std::uint32_t kPipelineVersion = 2;

class Writer {
 public:
  template <class T>
  void put(const T& v) { append(&v, sizeof v); }
  void put_text(const std::string& s) { put<std::uint64_t>(s.size()), append(s.data(), s.size()); }
  template <class T>
  void put_array(const T* data, std::size_t count, std::size_t per = 1) { append(data, count * per * sizeof(*data)); }
  void append(const void* p, std::size_t n) { bytes.append(static_cast<const char*>(p), n); }
  std::string bytes;
};

class Reader {
 public:
  Reader(const std::string& bytes, std::string file) : b_(bytes), file_(std::move(file)) {}
  template <class T>
  bool get(T& v, const char* section) {
    if (!need(sizeof v, section)) return false;
    std::memcpy(&v, b_.data() + at_, sizeof v);
    at_ += sizeof v;
    return true;
  }
  bool get_text(std::string& s, const char* section) {
    std::uint64_t n = 0;
    if (!get(n, section) || !need(n, section)) return false;
    s.assign(b_.data() + at_, n);
    at_ += n;
    return true;
  }
  template <class T>
  bool get_array(std::vector<T>& out, std::uint64_t count, const char* section) {
    if (count > (b_.size() - at_) / sizeof(T)) return fail(section, "truncated: it counts more entries than the file holds");
    out.resize(count);
    if (count > 0) std::memcpy(out.data(), b_.data() + at_, count * sizeof(T));  // an empty vector's data() may be null
    at_ += count * sizeof(T);
    return true;
  }
  bool fail(const char* section, const std::string& why) {
    if (!error) error = bad_input(file_, section, why);
    return false;
  }
  std::size_t at() const { return at_; }
  std::optional<Error> error;

 private:
  bool need(std::uint64_t n, const char* section) {
    if (n > b_.size() - at_) return fail(section, "truncated: the file ends inside this section");
    return true;
  }
  const std::string& b_;
  std::string file_;
  std::size_t at_ = 0;
};

}  // namespace

Status write_prepared(const std::string& path, const PreparedOrgan& o) {
  Writer w;
  w.append(kMagic, kMagicBytes);
  w.put(kFormatVersion);
  w.put_text(o.recipe);
  w.put_text(o.source_digest);
  w.put(o.organ_voxels), w.put(o.organ_volume), w.put(o.spacing), w.put(o.skin_h);
  w.put<std::uint64_t>(o.points.size());
  for (const Vec3& p : o.points) w.put_array(p.data(), 3);
  w.put_array(o.volumes.data(), o.volumes.size());
  w.put<std::uint64_t>(o.surface.vertices.size());
  for (const Vec3& p : o.surface.vertices) w.put_array(p.data(), 3);
  w.put<std::uint64_t>(o.surface.triangles.size());
  for (const auto& t : o.surface.triangles) w.put_array(t.data(), 3);
  w.put<std::uint64_t>(o.skin.begin.size());
  w.put_array(o.skin.begin.data(), o.skin.begin.size());
  w.put<std::uint64_t>(o.skin.particle.size());
  w.put_array(o.skin.particle.data(), o.skin.particle.size());
  w.put_array(o.skin.weight.data(), o.skin.weight.size());
  w.put(o.skin.fallback_vertices);
  Fnv1a h;
  h.mix(w.bytes);
  w.put(h.value);
  // written whole to a temporary name, then renamed: a reader never sees half a file
  return write_file_atomically(path, w.bytes);
}

Status write_all(const std::string& path, int fd, const std::string& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ::ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      if (err == ENOSPC || err == EDQUOT)
        return bad_input(path, "", "cannot be written: the disk is full (" + std::to_string(bytes.size() - done) + " of " + std::to_string(bytes.size()) +
                                       " bytes left to write); free some space or choose another folder");
      return bad_input(path, "", std::string("cannot be written: ") + std::strerror(err));
    }
    done += static_cast<std::size_t>(n);
  }
  return Ok{};
}

Status write_file_atomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = unique_partial_name(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return bad_input(path, "", std::string("cannot be written: ") + std::strerror(errno) + " (is the folder there and writable?)");
  Status written = write_all(path, fd, bytes);
  if (::close(fd) != 0 && written) written = bad_input(path, "", std::string("cannot be written: ") + std::strerror(errno));
  std::error_code ec;
  if (!written) {
    std::filesystem::remove(tmp, ec);
    return written;
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return internal_error(path, "could not be renamed into place: " + ec.message());
  }
  return Ok{};
}

std::string unique_partial_name(const std::string& path) {
  static std::atomic<std::uint64_t> calls{0};
  return path + "." + std::to_string(::getpid()) + "-" + std::to_string(calls.fetch_add(1)) + ".partial";
}

Expected<PreparedOrgan> read_prepared(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return bad_input(path, "", "no such model file");
  // the magic and the size before the whole file is read: a foreign or absurd file costs no memory
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return bad_input(path, "", "cannot read its size: " + ec.message());
  std::ifstream f(path, std::ios::binary);
  std::string bytes(kMagicBytes, '\0');
  if (!f.read(bytes.data(), static_cast<std::streamsize>(kMagicBytes)) || bytes != kMagic)
    return bad_input(path, "magic", "not a lapsph model file (made by `lapsph prepare`)");
  if (size > kMaxModelBytes)
    return bad_input(path, "", "the file is " + std::to_string(size) + " bytes, more than a model file may hold (" +
                                   std::to_string(kMaxModelBytes >> 30) + " GiB: the particles of a 2^30-voxel organ and its surface)");
  bytes.resize(static_cast<std::size_t>(size));
  f.read(bytes.data() + kMagicBytes, static_cast<std::streamsize>(size - kMagicBytes));
  bytes.resize(kMagicBytes + static_cast<std::size_t>(f.gcount()));  // shorter if the file shrank meanwhile
  if (bytes.size() < kMagicBytes + 4 + 8) return bad_input(path, "", "truncated: too short for a model file");
  std::uint64_t stored = 0;
  std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
  Fnv1a h;
  h.mix(bytes.data(), bytes.size() - 8);
  Reader r(bytes, path);
  std::vector<char> magic;
  r.get_array(magic, kMagicBytes, "magic");
  std::uint32_t version = 0;
  r.get(version, "version");
  if (version != kFormatVersion)
    return bad_input(path, "version", "format version " + std::to_string(version) + ", this lapsph reads version " + std::to_string(kFormatVersion) + "; prepare it again");
  if (stored != h.value) return bad_input(path, "checksum", "the file is corrupt or truncated (its checksum does not match)");
  PreparedOrgan o;
  std::uint64_t n = 0, nv = 0, nt = 0, nb = 0, nnz = 0;
  std::vector<double> flat;
  std::vector<std::int32_t> tri;
  bool ok = r.get_text(o.recipe, "recipe") && r.get_text(o.source_digest, "source") && r.get(o.organ_voxels, "organ") &&
            r.get(o.organ_volume, "organ") && r.get(o.spacing, "organ") && r.get(o.skin_h, "organ") && r.get(n, "points") &&
            r.get_array(flat, n > bytes.size() ? bytes.size() : 3 * n, "points");
  if (ok) {
    o.points.resize(n);
    for (std::uint64_t i = 0; i < n; ++i) o.points[i] = Vec3(flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]);
    ok = r.get_array(o.volumes, n, "volumes") && r.get(nv, "surface") && r.get_array(flat, nv > bytes.size() ? bytes.size() : 3 * nv, "surface");
  }
  if (ok) {
    o.surface.vertices.resize(nv);
    for (std::uint64_t i = 0; i < nv; ++i) o.surface.vertices[i] = Vec3(flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]);
    ok = r.get(nt, "surface") && r.get_array(tri, nt > bytes.size() ? bytes.size() : 3 * nt, "surface");
  }
  if (ok) {
    o.surface.triangles.resize(nt);
    for (std::uint64_t i = 0; i < nt; ++i) {
      o.surface.triangles[i] = {tri[3 * i], tri[3 * i + 1], tri[3 * i + 2]};
      for (std::int32_t v : o.surface.triangles[i])
        if (v < 0 || static_cast<std::uint64_t>(v) >= nv) return bad_input(path, "surface", "a triangle refers to a vertex that does not exist");
    }
    ok = r.get(nb, "skin") && r.get_array(o.skin.begin, nb, "skin") && r.get(nnz, "skin") && r.get_array(o.skin.particle, nnz, "skin") &&
         r.get_array(o.skin.weight, nnz, "skin") && r.get(o.skin.fallback_vertices, "skin");
  }
  if (!ok) return *r.error;
  if (r.at() + 8 != bytes.size()) return bad_input(path, "checksum", "unexpected bytes after the last section");
  if (nb != nv + 1 || o.skin.begin.front() != 0 || static_cast<std::uint64_t>(o.skin.begin.back()) != nnz)
    return bad_input(path, "skin", "the skin weights do not match the surface");
  for (std::size_t i = 1; i < o.skin.begin.size(); ++i)
    if (o.skin.begin[i] < o.skin.begin[i - 1]) return bad_input(path, "skin", "the skin offsets decrease");
  for (std::int32_t p : o.skin.particle)
    if (p < 0 || static_cast<std::uint64_t>(p) >= n) return bad_input(path, "skin", "a skin weight refers to a particle that does not exist");
  if (n == 0 || !(o.spacing > 0)) return bad_input(path, "points", "the model has no particles");
  return o;
}

std::string default_cache_dir() {
  if (const char* d = std::getenv("LAPSPH_CACHE_DIR"); d && *d) return d;
  if (const char* d = std::getenv("XDG_CACHE_HOME"); d && *d) return (std::filesystem::path(d) / "lapsph").string();
  if (const char* d = std::getenv("HOME"); d && *d) return (std::filesystem::path(d) / ".cache" / "lapsph").string();
  return "";
}

Expected<PreparedOrgan> prepare_cached(const OrganRecipe& recipe, const std::string& cache_dir, const std::string& scene_file,
                                       const std::string& json_path, const ProgressFn& progress, bool* hit, std::uint64_t max_particles) {
  if (hit) *hit = false;
  if (cache_dir.empty()) return prepare_organ(recipe, scene_file, json_path, progress, max_particles);
  auto digest = source_digest(recipe.source.file);
  if (!digest) return bad_input(scene_file, json_path + (recipe.source.kind == OrganSource::kVolume ? ".volume.file" : ".mesh.file"), digest.error().what());
  Fnv1a key;
  key.mix(*digest);
  key.mix(recipe.describe());
  key.mix(&kFormatVersion, sizeof kFormatVersion);
  key.mix(&kPipelineVersion, sizeof kPipelineVersion);
  char name[32];
  std::snprintf(name, sizeof name, "%016llx.lapm", static_cast<unsigned long long>(key.value));
  const std::filesystem::path file = std::filesystem::path(cache_dir) / name;
  if (auto cached = read_prepared(file.string()); cached && cached->recipe == recipe.describe() && cached->source_digest == *digest) {
    if (hit) *hit = true;
    return cached;
  }
  auto fresh = prepare_organ(recipe, scene_file, json_path, progress, max_particles);
  if (!fresh) return fresh;
  std::error_code ec;
  std::filesystem::create_directories(cache_dir, ec);
  (void)write_prepared(file.string(), *fresh);  // a cache that cannot be written only costs time
  return fresh;
}

}  // namespace lapsph
