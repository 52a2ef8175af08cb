// DICOM series (JPEG 2000 and JPEG-LS via GDCM) and MetaImage readers, and the agreement of the
// DICOM CT with its NIfTI label map in the patient frame (issue: "one organ read from the DICOM
// series and from its NIfTI label map lands in the same place").
//
// Data: tests/data/totalseg-ct-dicom (8 of the 20 JPEG 2000 slices of TotalSegmentator's example
// series, and the full label map made from that series; Apache-2.0, LICENSE.md beside it).
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>

#include "lapsph/organ/volume.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

const std::string kData = std::string(LAPSPH_SOURCE_DIR) + "/tests/data/totalseg-ct-dicom";
const std::string kSlices = kData + "/slices";
const std::string kLabels = kData + "/example_seg_dicom.nii.gz";

fs::path scratch_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("lapsph_test_dicom_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<fs::path> slice_files() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kSlices)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

TEST(Dicom, ReadsTheJpeg2000SeriesWithItsGeometry) {
  auto ct = read_volume(kSlices);
  ASSERT_TRUE(ct) << ct.error().what();
  EXPECT_EQ(ct->dims[0], 512);
  EXPECT_EQ(ct->dims[1], 512);
  EXPECT_EQ(ct->dims[2], 8);
  // SOURCE.md: PixelSpacing 0.9765625 mm, slice step 2 mm, orientation 1\0\0\0\1\0 (LPS)
  const Vec3 s = ct->spacing();
  EXPECT_NEAR(s.x(), 0.9765625e-3, 1e-12);
  EXPECT_NEAR(s.y(), 0.9765625e-3, 1e-12);
  EXPECT_NEAR(s.z(), 2e-3, 1e-9);
  // LPS +x (towards the patient's left) is RAS -x; +y (posterior) is RAS -y; slices ascend in z
  EXPECT_LT(ct->linear(0, 0), 0.0);
  EXPECT_LT(ct->linear(1, 1), 0.0);
  EXPECT_GT(ct->linear(2, 2), 0.0);
  // the lowest of the 8 shipped slices (InstanceNumber 278) has ImagePositionPatient z = -788.5 mm
  EXPECT_NEAR(ct->origin.z(), -0.7885, 1e-9);
  // HU after RescaleIntercept -1024: air near -1000, bone above +300
  const auto [lo, hi] = std::minmax_element(ct->values.begin(), ct->values.end());
  EXPECT_LE(*lo, -1000.0f);
  EXPECT_GE(*hi, 300.0f);
}

TEST(Dicom, AgreesWithItsNiftiLabelMapOnTheLiver) {
  auto ct = read_volume(kSlices);
  auto labels = read_volume(kLabels);
  ASSERT_TRUE(ct) << ct.error().what();
  ASSERT_TRUE(labels) << labels.error().what();
  const Mat3 to_label = labels->linear.inverse();
  // every CT voxel centre falls on a label voxel centre: the two grids coincide
  double worst = 0.0;
  for (std::int64_t k = 0; k < ct->dims[2]; ++k)
    for (std::int64_t c = 0; c < 4; ++c) {
      const double i = (c & 1) ? ct->dims[0] - 1 : 0, j = (c & 2) ? ct->dims[1] - 1 : 0;
      const Vec3 f = to_label * (ct->position(i, j, static_cast<double>(k)) - labels->origin);
      worst = std::max(worst, (f - f.array().round().matrix()).cwiseAbs().maxCoeff());
    }
  EXPECT_LT(worst, 1e-3) << "CT voxel centres miss the label grid by " << worst << " voxel";

  // the label's slice at the lowest CT slice's height is the same slice of the same series
  const Vec3 lowest = to_label * (ct->origin - labels->origin);
  EXPECT_NEAR(labels->position(0, 0, std::round(lowest.z())).z(), -0.7885, 1e-9);

  // Anatomy: the liver label, carried into the CT through the patient frame, lands on liver-like HU
  // (50..150; the label's mean is about 90 HU). Shifting the label by d voxels along an axis shows
  // where it fits best. In plane, the fit peaks within one voxel of zero shift. Along z the signal is
  // too flat to locate (3 mm thick slices every 2 mm; measured: the fraction changes by 0.3 % over
  // +-2 slices), so z rests on the geometric check above. A reader that mirrored the image (the
  // classic LPS/RAS slip) puts the label on the spine and the spleen side: far below.
  auto liver = select_label(*labels, 5, "test", "label");
  ASSERT_TRUE(liver);
  auto in_window_fraction = [&](int axis, double shift, bool mirror) {
    long in = 0, all = 0;
    for (std::int64_t k = 0; k < ct->dims[2]; ++k)
      for (std::int64_t j = 0; j < ct->dims[1]; ++j)
        for (std::int64_t i = 0; i < ct->dims[0]; ++i) {
          Vec3 at(static_cast<double>(mirror ? ct->dims[0] - 1 - i : i), static_cast<double>(j), static_cast<double>(k));
          at[axis] += shift;
          if (!liver->contains(ct->position(at.x(), at.y(), at.z()))) continue;
          const float hu = ct->values[static_cast<std::size_t>(ct->index(i, j, k))];
          ++all, in += hu >= 50.0f && hu <= 150.0f;
        }
    return all ? static_cast<double>(in) / static_cast<double>(all) : 0.0;
  };
  const double aligned = in_window_fraction(0, 0.0, false);
  EXPECT_GT(aligned, 0.9);
  for (int axis = 0; axis < 2; ++axis) {
    int best = 0;
    double best_fraction = 0.0;
    for (int d = -3; d <= 3; ++d)
      if (const double f = in_window_fraction(axis, d, false); f > best_fraction) best = d, best_fraction = f;
    EXPECT_LE(std::abs(best), 1) << "axis " << axis << ": the label fits the CT best at a shift of " << best << " voxels";
  }
  // measured: 0.96 aligned, 0.56 mirrored
  EXPECT_LT(in_window_fraction(0, 0.0, true), aligned - 0.2) << "a mirrored image would fit as well: the test could not see a flip";
}

TEST(Dicom, ReadsJpegLsSlicesAsTheSameHu) {
  // JPEG-LS lossless copies of two slices decode to exactly the JPEG 2000 values
  const fs::path dir = scratch_dir("jpegls");
  const auto files = slice_files();
  for (int s = 0; s < 2; ++s) {
    Status st = copy_dicom_slice(files[static_cast<std::size_t>(s)].string(), (dir / files[static_cast<std::size_t>(s)].filename()).string(), {true, ""});
    ASSERT_TRUE(st) << st.error().what();
  }
  std::ifstream probe(dir / files[0].filename(), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(probe)), std::istreambuf_iterator<char>());
  EXPECT_NE(bytes.find("1.2.840.10008.1.2.4.80"), std::string::npos) << "the copy is not JPEG-LS lossless";
  auto ls = read_volume(dir.string());
  ASSERT_TRUE(ls) << ls.error().what();
  // the reference: the same two slices as JPEG 2000
  const fs::path j2k = scratch_dir("j2k");
  for (int s = 0; s < 2; ++s) fs::copy_file(files[static_cast<std::size_t>(s)], j2k / files[static_cast<std::size_t>(s)].filename());
  auto ref = read_volume(j2k.string());
  ASSERT_TRUE(ref) << ref.error().what();
  EXPECT_EQ(ls->dims, ref->dims);
  EXPECT_EQ(ls->values, ref->values);
  EXPECT_TRUE(ls->linear.isApprox(ref->linear, 1e-12));
  EXPECT_TRUE(ls->origin.isApprox(ref->origin, 1e-12));
}

TEST(Dicom, AFolderWithTwoSeriesIsRefusedWithTheListOrReadByUid) {
  const fs::path dir = scratch_dir("two_series");
  const auto files = slice_files();
  for (int s = 0; s < 3; ++s) fs::copy_file(files[static_cast<std::size_t>(s)], dir / files[static_cast<std::size_t>(s)].filename());
  const std::string other = "1.2.826.0.1.3680043.2.1125.42";
  for (int s = 3; s < 5; ++s) {
    Status st = copy_dicom_slice(files[static_cast<std::size_t>(s)].string(), (dir / ("other" + std::to_string(s))).string(), {false, other});
    ASSERT_TRUE(st) << st.error().what();
  }
  std::ofstream(dir / "README.txt") << "not DICOM";
  auto both = read_volume(dir.string());
  ASSERT_FALSE(both);
  const std::string m = both.error().what();
  EXPECT_NE(m.find("2 series"), std::string::npos) << m;
  EXPECT_NE(m.find(other + " (CT"), std::string::npos) << m;
  EXPECT_NE(m.find("3 files"), std::string::npos) << m;
  auto picked = read_volume(dir.string(), other);
  ASSERT_TRUE(picked) << picked.error().what();
  EXPECT_EQ(picked->dims[2], 2);
  auto missing = read_volume(dir.string(), "1.2.3");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().what().find("series 1.2.3 is not in the folder"), std::string::npos) << missing.error().what();
}

TEST(Dicom, AGapInTheSeriesAndAnEmptyFolderAreRefused) {
  const fs::path dir = scratch_dir("gap");
  const auto files = slice_files();
  for (int s : {0, 1, 3}) fs::copy_file(files[static_cast<std::size_t>(s)], dir / files[static_cast<std::size_t>(s)].filename());
  auto gap = read_volume(dir.string());
  ASSERT_FALSE(gap);
  EXPECT_NE(gap.error().what().find("a slice is missing"), std::string::npos) << gap.error().what();
  EXPECT_NE(gap.error().what().find("ImagePositionPatient"), std::string::npos) << gap.error().what();
  EXPECT_EQ(fs::path(gap.error().file).parent_path(), dir) << "a slice of the series, the one after the gap";
  EXPECT_NE(gap.error().what().find("from the slice before (CT."), std::string::npos) << "and the one before it: " << gap.error().what();
  EXPECT_NE(gap.error().what().find("allow_gaps"), std::string::npos) << "and how to accept it: " << gap.error().what();
  const fs::path empty = scratch_dir("empty");
  std::ofstream(empty / "notes.txt") << "hello";
  auto none = read_volume(empty.string());
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().what().find("no DICOM files"), std::string::npos) << none.error().what();
}

// A user who knows the series lacks a slice may accept it: "allow_gaps" fills each missing slice
// linearly between its neighbours, on the series' own step, and says so. The series less one inner
// slice (the first file whose absence makes a gap) reads back as the whole series but for that
// slice, which lies halfway between its neighbours. Against the real slice (2 mm CT slices) it is
// an estimate: printed, and asserted only to be closer to it than the farther neighbour is.
TEST(Dicom, AllowGapsFillsAMissingSliceBetweenItsNeighbours) {
  const auto files = slice_files();
  auto whole = read_volume(kSlices);
  ASSERT_TRUE(whole) << whole.error().what();
  const fs::path dir = scratch_dir("allow_gaps");
  std::size_t left_out = 0;
  for (; left_out < files.size(); ++left_out) {  // an inner slice: an end slice leaves no gap
    fs::remove_all(dir);
    fs::create_directories(dir);
    for (std::size_t s = 0; s < files.size(); ++s)
      if (s != left_out) fs::copy_file(files[s], dir / files[s].filename());
    if (!read_volume(dir.string())) break;
  }
  ASSERT_LT(left_out, files.size()) << "no slice's absence made a gap";
  auto filled = read_volume(dir.string(), "", /*allow_gaps=*/true);
  ASSERT_TRUE(filled) << filled.error().what();
  ASSERT_EQ(filled->dims[2], whole->dims[2]);
  EXPECT_TRUE(filled->origin.isApprox(whole->origin, 1e-12));
  EXPECT_TRUE(filled->linear.isApprox(whole->linear, 1e-9)) << "the series' step, not the gap";
  ASSERT_EQ(filled->notes.size(), 1u);
  EXPECT_NE(filled->notes[0].find("1 missing slice(s) after CT."), std::string::npos) << filled->notes[0];
  const std::int64_t plane = filled->dims[0] * filled->dims[1];
  auto slice = [&](const Volume& v, std::int64_t k, std::int64_t p) { return v.values[static_cast<std::size_t>(k * plane + p)]; };
  std::vector<std::int64_t> differing;
  for (std::int64_t k = 0; k < filled->dims[2]; ++k)
    for (std::int64_t p = 0; p < plane; ++p)
      if (slice(*filled, k, p) != slice(*whole, k, p)) {
        differing.push_back(k);
        break;
      }
  ASSERT_EQ(differing.size(), 1u) << "every slice but the missing one is read as it is";
  const std::int64_t k = differing[0];
  ASSERT_GT(k, 0);
  ASSERT_LT(k, filled->dims[2] - 1);
  double worst = 0, to_real = 0, to_below = 0, to_above = 0;
  for (std::int64_t p = 0; p < plane; ++p) {
    const double below = slice(*whole, k - 1, p), above = slice(*whole, k + 1, p), real = slice(*whole, k, p), made = slice(*filled, k, p);
    worst = std::max(worst, std::abs(made - 0.5 * (below + above)));
    to_real += std::abs(made - real), to_below += std::abs(below - real), to_above += std::abs(above - real);
  }
  std::printf("  filled slice %lld: %.3f HU from the real one on average; its neighbours %.4f and %.4f HU\n", static_cast<long long>(k),
              to_real / plane, to_below / plane, to_above / plane);
  EXPECT_LT(worst, 1e-3) << "halfway between its neighbours";
  EXPECT_LT(to_real, std::max(to_below, to_above));
  auto nifti = read_volume(kLabels, "", true);
  ASSERT_FALSE(nifti);
  EXPECT_EQ(nifti.error().path, "allow_gaps");
}

namespace {

std::string file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The series copied into `name`, with slice 1 replaced by `edit` of its bytes.
fs::path series_with_slice_one(const std::string& name, const std::function<void(std::string&)>& edit) {
  const fs::path dir = scratch_dir(name);
  const auto files = slice_files();
  for (const fs::path& f : files) fs::copy_file(f, dir / f.filename());
  std::string bytes = file_bytes(files[1]);
  edit(bytes);
  std::ofstream(dir / files[1].filename(), std::ios::binary | std::ios::trunc) << bytes;
  return dir;
}

// Replaces a decimal-string element's value (explicit VR: tag, "DS", 16-bit length) in place,
// padded with spaces to its length.
void set_decimal(std::string& bytes, const char tag[4], const std::string& value) {
  const std::size_t at = bytes.find(std::string(tag, 4) + "DS");
  ASSERT_NE(at, std::string::npos);
  const std::size_t length = static_cast<unsigned char>(bytes[at + 6]) | static_cast<std::size_t>(static_cast<unsigned char>(bytes[at + 7])) << 8;
  ASSERT_LE(value.size(), length);
  bytes.replace(at + 8, length, value + std::string(length - value.size(), ' '));
}

}  // namespace

// A damaged series is refused, naming the slice and the field, never read with a guessed value:
// GDCM's accessors return 1 mm for a zero PixelSpacing, unit vectors for a degenerate orientation
// and ignore a zero or NaN RescaleSlope; and a slice cut short or zeroed is no longer DICOM to
// GDCM's scanner, which skipped it, so the series shrank by a slice without a word.
TEST(Dicom, DamagedSlicesAreRefusedByName) {
  const auto files = slice_files();
  const std::string slice = files[1].filename().string();
  struct Case { std::string name; std::function<void(std::string&)> edit; std::string field, reason; };
  const Case cases[] = {
      {"spacing", [](std::string& b) { set_decimal(b, "\x28\x00\x30\x00", "0\\0"); }, "PixelSpacing", "expected two positive spacings"},
      {"spacing_nan", [](std::string& b) { set_decimal(b, "\x28\x00\x30\x00", "nan\\1"); }, "PixelSpacing", "expected two positive spacings"},
      {"orientation", [](std::string& b) { set_decimal(b, "\x20\x00\x37\x00", "0\\0\\0\\0\\0\\0"); }, "ImageOrientationPatient", "orthogonal unit vectors"},
      {"slope", [](std::string& b) { set_decimal(b, "\x28\x00\x53\x10", "0"); }, "RescaleSlope", "not zero"},
      {"position", [](std::string& b) { set_decimal(b, "\x20\x00\x32\x00", "nan\\0\\0"); }, "ImagePositionPatient", "three finite numbers"},
      {"cut", [](std::string& b) { b.resize(132); }, "", "cut off after the DICOM preamble"},
      {"cut_meta", [](std::string& b) { b.resize(180); }, "", "cut off inside its file meta information"},
      {"zeroed", [](std::string& b) { b.assign(b.size(), '\0'); }, "", "not a readable DICOM file"},
      // a JPEG 2000 fragment that claims 3.75 GB: GDCM would allocate and zero-fill that much
      {"fragment", [](std::string& b) {
         const std::size_t at = b.find(std::string("\xe0\x7f\x10\x00OB\x00\x00\xff\xff\xff\xff", 12));
         ASSERT_NE(at, std::string::npos);
         const std::uint32_t claim = 0xf0000000u;
         std::memcpy(b.data() + at + 24, &claim, 4);  // past the empty offset table's item: the first fragment's length
       }, "(7FE0,0010)", "a fragment of the pixel data at byte 4844 claims 4026531840 bytes, but only"},
      // two bytes that are no VR: read as implicit VR, as GDCM reads them, their length is 2.8 GB
      {"not_a_vr", [](std::string& b) {
         const std::size_t at = b.find(std::string("\x28\x00\x55\x10LO", 6));  // WindowCenterWidthExplanation
         ASSERT_NE(at, std::string::npos);
         b.replace(at + 4, 4, std::string("\x3a\xa3\x5f\xa5", 4));
       }, "(0028,1055)", "claims 2774508346 bytes, but only"},
      // the same in a bare data set (no preamble, as GDCM also reads): 5.6 s and 1.8 GB before
      {"bare_not_a_vr", [](std::string& b) {
         b.erase(0, 132);
         const std::size_t at = b.find(std::string("\x28\x00\x55\x10LO", 6));
         ASSERT_NE(at, std::string::npos);
         b.replace(at + 4, 4, std::string("\x3a\xa3\x5f\xa5", 4));
       }, "(0028,1055)", "claims 2774508346 bytes, but only"},
  };
  for (const Case& c : cases) {
    const fs::path dir = series_with_slice_one("damaged_" + c.name, c.edit);
    auto v = read_volume(dir.string());
    ASSERT_FALSE(v) << c.name << ": the damaged series was read";
    EXPECT_EQ(v.error().kind, ErrorKind::kBadInput) << c.name;
    EXPECT_NE(v.error().file.find(slice), std::string::npos) << c.name << ": names the slice: " << v.error().what();
    EXPECT_EQ(v.error().path, c.field) << c.name << ": " << v.error().what();
    EXPECT_NE(v.error().message.find(c.reason), std::string::npos) << c.name << ": " << v.error().what();
    if (c.field.empty() || c.field.front() == '(') {  // a slice cut off: the message says how to go on without it
      EXPECT_NE(v.error().message.find("\"allow_gaps\": true"), std::string::npos) << c.name << ": " << v.error().what();
    }
    fs::remove_all(dir);
  }
  // a slice without its preamble is a bare data set, which GDCM reads, and so is the series
  const fs::path bare = series_with_slice_one("bare", [](std::string& b) { b.erase(0, 132); });
  EXPECT_TRUE(read_volume(bare.string())) << "a bare data set is a slice";
  fs::remove_all(bare);
  // files that are not slices may sit beside them
  const fs::path notes = series_with_slice_one("notes", [](std::string&) {});
  std::ofstream(notes / "README.txt") << "exported by hand";
  EXPECT_TRUE(read_volume(notes.string())) << "a note beside the slices is not a damaged slice";
  fs::remove_all(notes);
}

// MetaImage: ITK's LPS geometry. A file written by hand with a known TransformMatrix and Offset
// lands where the same voxels written as NIfTI (RAS) land.
TEST(MetaImage, RawAndCompressedHonourOffsetSpacingAndDirection) {
  const fs::path dir = scratch_dir("mha");
  const std::int64_t nx = 4, ny = 3, nz = 2;
  std::vector<std::int16_t> data(nx * ny * nz);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::int16_t>(i * 7 - 20);
  const std::string header =
      "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
      "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 10 -20 30\nElementSpacing = 0.5 0.75 2\n"
      "DimSize = 4 3 2\nElementType = MET_SHORT\n";
  {
    std::ofstream f(dir / "a.mha", std::ios::binary);
    f << header << "ElementDataFile = LOCAL\n";
    f.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * 2));
  }
  {
    std::ofstream f(dir / "b.mhd");
    f << header << "ElementDataFile = b.raw\n";
    std::ofstream r(dir / "b.raw", std::ios::binary);
    r.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * 2));
  }
  for (const char* name : {"a.mha", "b.mhd"}) {
    auto v = read_volume((dir / name).string());
    ASSERT_TRUE(v) << v.error().what();
    EXPECT_EQ(v->dims, (std::array<std::int64_t, 3>{nx, ny, nz}));
    EXPECT_EQ(v->values[5], 15.0f);
    // LPS: axis i runs along +y (posterior) with 0.5 mm, axis j along -x (towards the right) with
    // 0.75 mm; voxel (0,0,0) at LPS (10, -20, 30) mm = RAS (-10, 20, 30) mm
    EXPECT_TRUE(v->origin.isApprox(Vec3(-0.010, 0.020, 0.030), 1e-12)) << v->origin.transpose();
    EXPECT_TRUE(v->position(1, 0, 0).isApprox(Vec3(-0.010, 0.0195, 0.030), 1e-12)) << v->position(1, 0, 0).transpose();
    EXPECT_TRUE(v->position(0, 1, 0).isApprox(Vec3(-0.00925, 0.020, 0.030), 1e-12)) << v->position(0, 1, 0).transpose();
    EXPECT_TRUE(v->position(0, 0, 1).isApprox(Vec3(-0.010, 0.020, 0.032), 1e-12));
  }
  // truncated data and zero spacing are refused by field
  {
    std::ofstream f(dir / "short.mha", std::ios::binary);
    f << header << "ElementDataFile = LOCAL\n";
    f.write(reinterpret_cast<const char*>(data.data()), 10);
  }
  auto cut = read_volume((dir / "short.mha").string());
  ASSERT_FALSE(cut);
  EXPECT_NE(cut.error().what().find("truncated"), std::string::npos) << cut.error().what();
  {
    std::ofstream f(dir / "zero.mha", std::ios::binary);
    std::string h = header;
    h.replace(h.find("0.5 0.75 2"), 10, "0.5 0 2");
    f << h << "ElementDataFile = LOCAL\n";
    f.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * 2));
  }
  auto zero = read_volume((dir / "zero.mha").string());
  ASSERT_FALSE(zero);
  EXPECT_NE(zero.error().what().find("ElementSpacing: expected positive spacings"), std::string::npos) << zero.error().what();
}
