// Organ preparation (paper Sec. 2): CT or mesh -> organ mask -> physics particles, display surface
// and skin weights (eq. 12). `lapsph prepare` writes the result as a model file; scenes reference
// model files, or a CT/mesh directly, in which case the result is cached by content hash.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "lapsph/engine/error.h"
#include "lapsph/engine/types.h"
#include "lapsph/engine/skinning.h"
#include "lapsph/organ/surface.h"
#include "lapsph/organ/volume.h"

namespace lapsph {

// An organ from a label map: the voxels of `file` equal to `label`.

// Where an organ comes from and how it is selected.
struct OrganSource {
  enum Kind { kVolume, kMesh } kind = kVolume;
  std::string file;                       // a volume file, a DICOM folder, or a mesh
  std::string series;                     // DICOM SeriesInstanceUID ("" = the folder's only series)
  bool allow_gaps = false;                // DICOM: fill missing slices by linear interpolation (else refused)
  std::optional<int> label;               // volume: the voxels of this label ...
  std::optional<WindowSelection> window;  // ... or of this intensity window and component
  int opening = 0, closing = 0;           // morphological clean-up radii, voxels
  double mesh_scale = 1e-3;               // mesh units -> m (files in mm)
  double voxel = 0.0;                     // mesh voxelisation edge, m (0: a quarter of the spacing)
  // Keep only the voxels whose centres lie in this box (patient frame, m): the part of an organ a
  // scene needs, e.g. a lobe's tip at a fine spacing. Unset: the whole organ.
  struct Box {
    Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
  };
  std::optional<Box> crop;
};

// Everything that determines a prepared organ.
struct OrganRecipe {
  OrganSource source;
  double spacing = 0.0;                   // particle lattice spacing, m ...
  long long particles = 0;                // ... or a target count (sets the coarse spacing)
  bool near_surface = false;              // refine the lattice in the surface layer (8x density)
  std::optional<Vec3> lattice_anchor;     // m: planes through it along the axes are cell faces (unset: centred)
  int smoothing = 10;                     // Taubin iteration pairs on a CT surface
  double blur_voxels = 1.0;               // Gaussian sigma (voxels) on a CT mask before extraction (0: binary)
  long long triangles = 0;                // decimate the display surface to this many (0: keep all)
  double skin_support = 2.0;              // skin kernel support h, in spacings

  // One line holding every field, in a fixed order: the cache key's parameter part, and the
  // provenance stored in the model file.
  std::string describe() const;
};

struct PreparedOrgan {
  std::string recipe;                     // OrganRecipe::describe() of what made it
  std::string source_digest;              // content hash of the source file(s), hex
  std::int64_t organ_voxels = 0;          // selected voxels (of the CT, or of the voxelised mesh)
  double organ_volume = 0.0;              // m^3, of the selected voxels
  double spacing = 0.0;                   // coarse particle spacing, m
  std::vector<Vec3> points;               // m, patient frame
  std::vector<double> volumes;            // m^3, summing to organ_volume within 2 %
  TriangleMesh surface;                   // closed, outward; display level of detail
  double skin_h = 0.0;                    // skin kernel support, m
  SkinWeights skin;                       // surface vertex -> particles (eq. 12)
  // what the volume's reader made up (Volume::notes): warnings of the run that prepared it, not
  // kept in a model file
  std::vector<std::string> notes;
};

// Reports a stage and its completed fraction in [0, 1].
using ProgressFn = std::function<void(const std::string& stage, double fraction)>;

// `scene_file` and `json_path` name where the recipe came from, for messages. `max_particles`
// refuses, before sampling, a spacing that would make more.
Expected<PreparedOrgan> prepare_organ(const OrganRecipe& recipe, const std::string& scene_file, const std::string& json_path,
                                      const ProgressFn& progress = {}, std::uint64_t max_particles = 50'000'000);

// The content hash of a file, or of every file of a folder (names and bytes, in name order).
Expected<std::string> source_digest(const std::string& path);

// Model files (.lapm): binary, little endian, with a trailing checksum; see src/organ/model_file.cpp.
Status write_prepared(const std::string& path, const PreparedOrgan& organ);

// A temporary name beside `path` for writing it whole before a rename: unique to this process and
// call, so that concurrent writers of the same file (two `prepare` runs, two sessions) never share one.
std::string unique_partial_name(const std::string& path);

// Writes `bytes` whole to `path`: to unique_partial_name(path), flushed, then renamed, so a reader
// never sees half a file. Errors name the reason the system gave; a full disk (ENOSPC, EDQUOT)
// says so, and the partial file is removed.
Status write_file_atomically(const std::string& path, const std::string& bytes);

// Reads a whole file, gzip-compressed or plain (src/organ/volume_io.cpp, behind zlib), refusing
// one that holds or inflates to more than `limit` bytes, or a corrupt stream, by name.
Expected<std::string> read_file_maybe_gzip(const std::string& path, std::uint64_t limit);
// The loop under it: all of `bytes` to the open descriptor `fd`, errors naming `path`.
Status write_all(const std::string& path, int fd, const std::string& bytes);
Expected<PreparedOrgan> read_prepared(const std::string& path);

// The cache folder: $LAPSPH_CACHE_DIR, else $XDG_CACHE_HOME/lapsph, else $HOME/.cache/lapsph;
// "" (no cache) when none is set.
std::string default_cache_dir();

// prepare_organ through the cache: the key hashes the source's content and the recipe, so a
// changed file or parameter is prepared afresh. `hit` tells whether the cache answered.
Expected<PreparedOrgan> prepare_cached(const OrganRecipe& recipe, const std::string& cache_dir, const std::string& scene_file,
                                       const std::string& json_path, const ProgressFn& progress = {}, bool* hit = nullptr,
                                       std::uint64_t max_particles = 50'000'000);

}  // namespace lapsph
