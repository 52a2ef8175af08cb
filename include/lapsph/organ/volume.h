// Medical volumes (paper Sec. 2): CT intensities or label maps on a voxel grid, in one patient frame.
//
// The lapsph patient frame is NIfTI's RAS+ in metres: +x towards the patient's Right, +y Anterior,
// +z Superior. (DICOM's LPS+ differs by the signs of x and y; a DICOM reader converts.)
#pragma once

#include <optional>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "lapsph/engine/error.h"
#include "lapsph/engine/types.h"

namespace lapsph {

// The most voxels a volume may have: 2^30, 4 GiB of voxel values (a whole-body CT at 0.5 mm is
// about 2^30). A header that claims more is refused before anything is allocated.
inline constexpr std::int64_t kMaxVolumeVoxels = std::int64_t{1} << 30;

struct Volume {
  std::string file;
  std::array<std::int64_t, 3> dims{0, 0, 0};  // voxels along i, j, k
  Mat3 linear = Mat3::Identity();             // index (i, j, k) -> patient frame, m per voxel step
  Vec3 origin = Vec3::Zero();                 // patient position of voxel (0, 0, 0)'s centre, m
  std::vector<float> values;                  // i fastest, then j, then k
  std::vector<std::string> notes;             // what the reader made up, for warnings (a DICOM series' filled gaps)

  // the readers keep dims positive with a product of at most kMaxVolumeVoxels
  std::int64_t count() const { return dims[0] * dims[1] * dims[2]; }
  std::int64_t index(std::int64_t i, std::int64_t j, std::int64_t k) const { return (k * dims[1] + j) * dims[0] + i; }
  Vec3 position(double i, double j, double k) const { return linear * Vec3(i, j, k) + origin; }
  double voxel_volume() const { return std::abs(linear.determinant()); }  // m^3
  Vec3 spacing() const { return Vec3(linear.col(0).norm(), linear.col(1).norm(), linear.col(2).norm()); }
};

// NIfTI-1 or NIfTI-2, single file, plain (.nii) or gzip-compressed (.nii.gz). The sform is used when
// present, else the qform, else pixdim alone; scl_slope/scl_inter are applied. Errors name the file,
// the header field and the reason (a truncated file, zero or negative spacing, an unknown datatype).
Expected<Volume> read_nifti(const std::string& path);

// NRRD (.nrrd with attached data, or .nhdr with a data file): raw or gzip, little endian, RAS or
// LPS "space directions" (LPS is converted to RAS), or "spacings".
Expected<Volume> read_nrrd(const std::string& path);

// MetaImage (.mhd with a data file, or .mha): raw or zlib, little endian, ITK's LPS geometry
// (converted to RAS).
Expected<Volume> read_metaimage(const std::string& path);

// A DICOM series in a folder (one slice per file; any transfer syntax GDCM decodes, JPEG 2000 and
// JPEG-LS included). Slices are ordered along the slice normal; ImagePositionPatient,
// ImageOrientationPatient and PixelSpacing give the geometry (LPS, converted to RAS); Rescale
// Slope/Intercept give HU. A folder with several series needs `series_uid` (SeriesInstanceUID);
// without it the error lists them. The slice step is the smallest distance between neighbouring
// slices; a distance of several steps is a gap (slices missing from the folder), refused naming the
// slice after it unless `allow_gaps`: then each missing slice is interpolated linearly between its
// neighbours, and Volume::notes says where.
Expected<Volume> read_dicom_series(const std::string& folder, const std::string& series_uid, bool allow_gaps = false);

// Rewrites one DICOM slice with another transfer syntax (JPEG-LS lossless, or uncompressed explicit
// little endian) and optionally another SeriesInstanceUID: for tests and tools.
struct DicomCopy {
  bool jpeg_ls = false;
  std::string series_uid;  // "" keeps it
};
Status copy_dicom_slice(const std::string& in, const std::string& out, const DicomCopy& how);

// By file name: .nii / .nii.gz (NIfTI), .nrrd / .nhdr (NRRD), .mhd / .mha (MetaImage), a folder
// (a DICOM series: `series_uid` picks one when the folder holds several).
Expected<Volume> read_volume(const std::string& path, const std::string& series_uid = "", bool allow_gaps = false);

// Writes a NIfTI-1 (.nii or .nii.gz) with an sform: for tests and tools.
Status write_nifti(const std::string& path, const Volume& volume, std::int16_t datatype);

// One organ selected from a label map: the voxels equal to `label`.
struct OrganMask {
  const Volume* volume = nullptr;
  std::vector<std::uint8_t> inside;  // (voxels)
  std::int64_t voxels = 0;
  double volume_m3 = 0.0;            // voxels * voxel volume
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();  // patient-frame bounds of the selected voxels (centres +- half a voxel)

  bool contains(const Vec3& p) const;  // is the voxel nearest p selected?
  Vec3 centroid() const;               // of the selected voxels' centres, m
};

// Recounts voxels, volume and bounds after `inside` changed.
void update_mask_measures(OrganMask& mask);

// `path` is the JSON path for messages; an absent label lists the labels that are present.
Expected<OrganMask> select_label(const Volume& volume, int label, const std::string& scene_file, const std::string& path);

// Voxels with lo <= value <= hi (HU for CT), then one 6-connected component: all of them, the
// largest (ties: the first in voxel order), or the one holding the seed point.
struct WindowSelection {
  double lo = 0.0, hi = 0.0;
  enum Component { kAll, kLargest, kSeed } component = kLargest;
  Vec3 seed = Vec3::Zero();  // m, patient frame (kSeed)
};

// Voxels in an intensity window, then one 6-connected component.
Expected<OrganMask> select_window(const Volume& volume, const WindowSelection& window, const std::string& scene_file, const std::string& path);

// Morphological clean-up with a 6-connected structuring element of the given radius (voxels): an
// opening (erode, then dilate) removes specks and thin bridges; a closing (dilate, then erode) fills
// pinholes and narrow gaps. Refused when nothing is left.
Status clean_mask(OrganMask& mask, int opening, int closing, const std::string& scene_file, const std::string& path);

// Particles filling a mask on a cubic lattice of `spacing` (m) aligned with the patient axes; with
// `refine_near_surface`, cells that are not deep inside are split into eight of spacing/2. Each
// lattice cell's coverage (the fraction inside the mask) is estimated at sub-voxel resolution, and
// thinly covered cells give their volume to a neighbouring particle, so the volumes sum to the
// mask's. Deterministic. (Details in src/organ/organ_sampling.cpp.) The lattice is centred on the
// mask's bounds, or, given `anchor`, placed so that the three planes through it along the axes are
// faces of its cells (a face of the body there is then resolved by whole cells at any spacing).
struct MaskSample {
  std::vector<Vec3> points;     // m, patient frame
  std::vector<double> volumes;  // m^3
};
MaskSample sample_mask(const OrganMask& mask, double spacing, bool refine_near_surface = false,
                       const std::optional<Vec3>& anchor = std::nullopt);

}  // namespace lapsph
