// DICOM series (paper Sec. 2: organs "segmented from CT"). GDCM is used here and nowhere else; it
// decodes every transfer syntax the Debian build supports, JPEG 2000 (OpenJPEG) and JPEG-LS (CharLS)
// included. It decodes in a process of its own (run_isolated): GDCM asserts on some damaged headers,
// and that must not take lapsph down.
#include <gdcmDirectory.h>
#include <gdcmImage.h>
#include <gdcmAnonymizer.h>
#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageReader.h>
#include <gdcmByteValue.h>
#include <gdcmDataSet.h>
#include <gdcmImageWriter.h>
#include <gdcmScanner.h>
#include <gdcmTag.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "lapsph/organ/isolate.h"
#include "lapsph/organ/volume.h"

namespace lapsph {
namespace {

const gdcm::Tag kSeriesUid(0x0020, 0x000e), kSeriesDescription(0x0008, 0x103e), kModality(0x0008, 0x0060);

std::string clean(const char* s) {
  std::string t = s ? s : "";
  while (!t.empty() && (t.back() == ' ' || t.back() == '\0')) t.pop_back();
  return t;
}

struct Slice {
  std::string file;
  double along_normal = 0.0;  // mm
  Vec3 position;              // LPS, mm
};


// A decimal-string (DS) element's numbers, read from the file itself: GDCM's image accessors put
// defaults (1 mm spacing, unit vectors, slope 1) in place of a missing or unreadable element, and a
// CT whose geometry was guessed must not pass as measured. Empty when absent or not all numbers.
std::vector<double> decimal_values(const gdcm::DataSet& ds, const gdcm::Tag& tag) {
  if (!ds.FindDataElement(tag)) return {};
  const gdcm::ByteValue* bv = ds.GetDataElement(tag).GetByteValue();
  if (!bv || bv->GetLength() == 0 || bv->GetLength() > 1024) return {};
  const std::string text(bv->GetPointer(), bv->GetLength());
  std::vector<double> out;
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t end = std::min(text.find('\\', at), text.size());
    std::string item = text.substr(at, end - at);
    while (!item.empty() && (std::isspace(static_cast<unsigned char>(item.back())) || item.back() == '\0')) item.pop_back();
    std::size_t lead = 0;
    while (lead < item.size() && std::isspace(static_cast<unsigned char>(item[lead]))) ++lead;
    item = item.substr(lead);
    char* stop = nullptr;
    const double x = std::strtod(item.c_str(), &stop);
    if (item.empty() || *stop != '\0') return {};
    out.push_back(x);
    at = end + 1;
  }
  return out;
}

bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

std::string numbers(const std::vector<double>& v) {
  std::ostringstream s;
  s.precision(6);
  for (std::size_t i = 0; i < v.size(); ++i) s << (i ? "\\" : "") << v[i];
  return s.str();
}

// Files a DICOM folder may hold beside its slices; any other file that is not DICOM is taken for
// a damaged slice.
bool is_companion_file(const std::string& path) {
  const std::filesystem::path p(path);
  std::string ext = p.extension().string(), name = p.filename().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  static const char* const kinds[] = {".md", ".txt", ".json", ".xml", ".html", ".pdf", ".csv", ".jpg", ".jpeg", ".png", ".nii", ".gz", ".zip"};
  return name == "DICOMDIR" || name.rfind('.', 0) == 0 || std::find(std::begin(kinds), std::end(kinds), ext) != std::end(kinds);
}

constexpr std::int64_t kMaxSlicePixels = std::int64_t{1} << 26;  // 8192 x 8192: CT slices are 512 x 512
constexpr std::int64_t kMaxVoxels = std::int64_t{1} << 30;       // as for every volume reader

// GDCM's part, run in the child process
Expected<Volume> decode_dicom_series(const std::string& folder, const std::string& series_uid, bool allow_gaps) {
  // GDCM's warnings go to stderr, several lines each; what matters comes back as one error
  gdcm::Trace::WarningOff();
  gdcm::Trace::DebugOff();
  gdcm::Directory dir;
  dir.Load(folder, false);
  std::vector<std::string> files = dir.GetFilenames();
  std::sort(files.begin(), files.end());
  if (files.empty()) return bad_input(folder, "", "the folder holds no files");
  gdcm::Scanner scanner;
  scanner.AddTag(kSeriesUid);
  scanner.AddTag(kSeriesDescription);
  scanner.AddTag(kModality);
  if (!scanner.Scan(files)) return bad_input(folder, "", "the folder could not be scanned for DICOM files");
  std::map<std::string, std::vector<std::string>> series;  // UID -> files
  std::map<std::string, std::string> described;
  std::vector<std::string> damaged;
  for (const std::string& f : files) {
    if (!scanner.IsKey(f.c_str())) {  // not DICOM
      if (!is_companion_file(f)) damaged.push_back(f);
      continue;
    }
    const std::string uid = clean(scanner.GetValue(f.c_str(), kSeriesUid));
    series[uid].push_back(f);
    described[uid] = clean(scanner.GetValue(f.c_str(), kModality)) + " \"" + clean(scanner.GetValue(f.c_str(), kSeriesDescription)) + "\"";
  }
  if (series.empty()) return bad_input(folder, "", "no DICOM files in the folder (" + std::to_string(files.size()) + " other files)");
  if (!damaged.empty())
    return bad_input(damaged.front(), "",
                     "is not a readable DICOM file, beside " + std::to_string(files.size() - damaged.size()) +
                         " that are: a damaged or cut-off slice would leave a gap in the series; replace it, move files that are not slices out of the folder, or take it out of the folder and set \"allow_gaps\": true in the volume (lapsph prepare --allow-gaps) to fill its place by interpolation");
  std::string chosen = series_uid;
  if (chosen.empty()) {
    if (series.size() > 1) {
      std::ostringstream s;
      s << "the folder holds " << series.size() << " series; choose one by SeriesInstanceUID (\"series\"):";
      for (const auto& [uid, list] : series) s << " " << (uid.empty() ? "(empty UID)" : uid) << " (" << described[uid] << ", " << list.size() << " files);";
      std::string m = s.str();
      m.pop_back();
      return bad_input(folder, "SeriesInstanceUID", m);
    }
    chosen = series.begin()->first;
  } else if (!series.count(chosen)) {
    std::ostringstream s;
    s << "series " << chosen << " is not in the folder; present:";
    for (const auto& [uid, list] : series) s << " " << (uid.empty() ? "(empty UID)" : uid) << " (" << list.size() << " files)";
    return bad_input(folder, "SeriesInstanceUID", s.str());
  }
  const std::vector<std::string>& list = series[chosen];

  // geometry from the first slice; every slice must share it
  Volume v;
  v.file = folder;
  Vec3 row_dir = Vec3::UnitX(), col_dir = Vec3::UnitY(), normal = Vec3::UnitZ();
  double spacing_i = 0, spacing_j = 0;
  std::vector<Slice> slices;
  std::vector<std::vector<float>> pixels;
  for (const std::string& f : list) {
    gdcm::ImageReader reader;
    reader.SetFileName(f.c_str());
    if (!reader.Read()) return bad_input(f, "", "not a readable DICOM image");
    const gdcm::Image& image = reader.GetImage();
    if (image.GetNumberOfDimensions() != 2 && !(image.GetNumberOfDimensions() == 3 && image.GetDimension(2) == 1))
      return bad_input(f, "NumberOfFrames", "expected single-frame slices");
    const gdcm::PixelFormat format = image.GetPixelFormat();
    if (format.GetSamplesPerPixel() != 1) return bad_input(f, "SamplesPerPixel", "expected 1 (a greyscale CT)");
    const std::int64_t cols = image.GetDimension(0), rows = image.GetDimension(1);
    // the header's claims, checked before anything of their size is decoded
    if (cols < 1 || rows < 1 || cols * rows > kMaxSlicePixels)
      return bad_input(f, "Rows/Columns", "the header claims " + std::to_string(rows) + " x " + std::to_string(cols) + " pixels, outside 1 to 8192 x 8192");
    if (static_cast<std::int64_t>(list.size()) * cols * rows > kMaxVoxels)
      return bad_input(f, "Rows/Columns", "the series claims " + std::to_string(list.size()) + " slices of " + std::to_string(rows) + " x " +
                                              std::to_string(cols) + " pixels, more than the limit of 2^30 voxels");
    {
      std::error_code ec;
      const std::uintmax_t file_bytes = std::filesystem::file_size(f, ec);
      const std::int64_t claimed = cols * rows * std::max<std::int64_t>(1, format.GetBitsAllocated() / 8);
      if (!image.GetTransferSyntax().IsEncapsulated() && !ec && static_cast<std::uintmax_t>(claimed) > file_bytes)
        return bad_input(f, "Rows/Columns", "the header claims " + std::to_string(rows) + " x " + std::to_string(cols) + " pixels of " +
                                                std::to_string(format.GetBitsAllocated()) + " bits (" + std::to_string(claimed) +
                                                " bytes), but the file holds " + std::to_string(file_bytes) + " bytes");
    }
    const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
    const std::vector<double> pixel_spacing = decimal_values(ds, gdcm::Tag(0x0028, 0x0030));
    if (pixel_spacing.size() != 2 || !all_finite(pixel_spacing) || !(pixel_spacing[0] > 0 && pixel_spacing[1] > 0))
      return bad_input(f, "PixelSpacing", pixel_spacing.empty() ? "missing or not two numbers: the pixel size is unknown"
                                                                : "expected two positive spacings in mm, found " + numbers(pixel_spacing));
    const std::vector<double> orientation = decimal_values(ds, gdcm::Tag(0x0020, 0x0037));
    if (orientation.size() != 6 || !all_finite(orientation))
      return bad_input(f, "ImageOrientationPatient", "missing or not six numbers: the slice's orientation is unknown");
    const Vec3 r(orientation[0], orientation[1], orientation[2]), c(orientation[3], orientation[4], orientation[5]);
    const std::vector<double> position = decimal_values(ds, gdcm::Tag(0x0020, 0x0032));
    if (position.size() != 3 || !all_finite(position))
      return bad_input(f, "ImagePositionPatient", "missing or not three finite numbers: the slice's position is unknown");
    for (const auto& [tag, name] : {std::pair{gdcm::Tag(0x0028, 0x1053), "RescaleSlope"}, std::pair{gdcm::Tag(0x0028, 0x1052), "RescaleIntercept"}}) {
      if (!ds.FindDataElement(tag)) continue;  // absent: slope 1, intercept 0
      const std::vector<double> x = decimal_values(ds, tag);
      const bool slope = tag.GetElement() == 0x1053;
      if (x.size() != 1 || !std::isfinite(x[0]) || (slope && (x[0] == 0.0 || std::abs(x[0]) > 1e6)) || (!slope && std::abs(x[0]) > 1e7))
        return bad_input(f, name, std::string("expected a finite number") + (slope ? ", not zero, of magnitude up to 1e6" : " of magnitude up to 1e7") +
                                      ", found " + (x.empty() ? std::string("none") : numbers(x)));
    }
    const double* origin = image.GetOrigin();
    const double* spacing = image.GetSpacing();
    if (!(spacing[0] > 0 && spacing[1] > 0) || !std::isfinite(spacing[0] + spacing[1]))
      return bad_input(f, "PixelSpacing", "expected positive spacings, found " + std::to_string(spacing[1]) + "\\" + std::to_string(spacing[0]));
    if (std::abs(r.norm() - 1) > 1e-3 || std::abs(c.norm() - 1) > 1e-3 || std::abs(r.dot(c)) > 1e-3)
      return bad_input(f, "ImageOrientationPatient", "expected two orthogonal unit vectors");
    if (slices.empty()) {
      v.dims = {cols, rows, 0};
      row_dir = r, col_dir = c, normal = r.cross(c);
      spacing_i = spacing[0], spacing_j = spacing[1];
    } else if (cols != v.dims[0] || rows != v.dims[1]) {
      return bad_input(f, "Rows/Columns", "slices differ in size within the series (" + std::to_string(cols) + "x" + std::to_string(rows) + " vs " +
                                              std::to_string(v.dims[0]) + "x" + std::to_string(v.dims[1]) + ")");
    } else if ((r - row_dir).norm() > 1e-4 || (c - col_dir).norm() > 1e-4) {
      return bad_input(f, "ImageOrientationPatient", "slices differ in orientation within the series");
    } else if (std::abs(spacing[0] - spacing_i) > 1e-6 || std::abs(spacing[1] - spacing_j) > 1e-6) {
      return bad_input(f, "PixelSpacing", "slices differ in pixel spacing within the series");
    }
    const Vec3 p(origin[0], origin[1], origin[2]);
    slices.push_back({f, p.dot(normal), p});
    std::vector<char> buffer(image.GetBufferLength());
    if (!image.GetBuffer(buffer.data())) return bad_input(f, "PixelData", "could not be decoded (transfer syntax " + std::string(gdcm::TransferSyntax::GetTSString(image.GetTransferSyntax())) + ")");
    const double slope = image.GetSlope(), intercept = image.GetIntercept();
    std::vector<float> out(static_cast<std::size_t>(cols * rows));
    const std::size_t n = out.size();
    auto convert = [&](auto tag) {
      using T = decltype(tag);
      if (buffer.size() < n * sizeof(T)) return false;
      for (std::size_t i = 0; i < n; ++i) {
        T x;
        std::memcpy(&x, buffer.data() + i * sizeof(T), sizeof(T));
        out[i] = static_cast<float>(slope * static_cast<double>(x) + intercept);
      }
      return true;
    };
    bool ok = false;
    switch (format.GetScalarType()) {
      case gdcm::PixelFormat::UINT8: ok = convert(std::uint8_t{}); break;
      case gdcm::PixelFormat::INT8: ok = convert(std::int8_t{}); break;
      case gdcm::PixelFormat::UINT16: ok = convert(std::uint16_t{}); break;
      case gdcm::PixelFormat::INT16: ok = convert(std::int16_t{}); break;
      case gdcm::PixelFormat::UINT32: ok = convert(std::uint32_t{}); break;
      case gdcm::PixelFormat::INT32: ok = convert(std::int32_t{}); break;
      default: return bad_input(f, "BitsAllocated", std::string("unsupported pixel format ") + format.GetScalarTypeAsString());
    }
    if (!ok) return bad_input(f, "PixelData", "shorter than Rows x Columns");
    pixels.push_back(std::move(out));
  }
  // order along the normal; the slice step is the smallest distance between neighbours, and every
  // distance must be a whole number of steps: more than one is a gap, slices missing there
  std::vector<std::size_t> order(slices.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return slices[a].along_normal < slices[b].along_normal; });
  std::vector<std::int64_t> steps_to_next(order.size(), 1);  // slice steps from each slice to the next
  std::int64_t slice_count = static_cast<std::int64_t>(order.size());
  Vec3 step = normal;  // a single slice: unit thickness along the normal (mm)
  if (order.size() > 1) {
    double nominal = std::numeric_limits<double>::infinity();
    for (std::size_t k = 1; k < order.size(); ++k) {
      const double gap = slices[order[k]].along_normal - slices[order[k - 1]].along_normal;
      if (!(gap > 1e-6)) return bad_input(slices[order[k]].file, "ImagePositionPatient", "two slices of the series share a position");
      nominal = std::min(nominal, gap);
    }
    slice_count = 1;
    for (std::size_t k = 1; k < order.size(); ++k) {
      const double gap = slices[order[k]].along_normal - slices[order[k - 1]].along_normal;
      const double whole = std::round(gap / nominal);
      if (std::abs(gap - whole * nominal) > 0.01 * nominal + 1e-3 || whole > 1000)
        return bad_input(slices[order[k]].file, "ImagePositionPatient",
                         "slices are unevenly spaced: " + std::to_string(gap) + " mm from the slice before, not a whole number of the series' " +
                             std::to_string(nominal) + " mm steps");
      const auto n = static_cast<std::int64_t>(whole);
      if (n > 1 && !allow_gaps)
        return bad_input(slices[order[k]].file, "ImagePositionPatient",
                         "a slice is missing: " + std::to_string(gap) + " mm from the slice before (" +
                             std::filesystem::path(slices[order[k - 1]].file).filename().string() + "), where the series steps " +
                             std::to_string(nominal) + " mm, so " + std::to_string(n - 1) +
                             " slice(s) are not in the folder; add them, or set \"allow_gaps\": true in the volume (lapsph prepare --allow-gaps) to fill them by "
                             "linear interpolation");
      steps_to_next[k - 1] = n;
      slice_count += n;
    }
    if (v.dims[0] * v.dims[1] * slice_count > kMaxVoxels)
      return bad_input(folder, "ImagePositionPatient", "the series with its gaps filled would hold more than 2^30 voxels");
    step = (slices[order.back()].position - slices[order.front()].position) / static_cast<double>(slice_count - 1);
  }
  v.dims[2] = slice_count;
  Mat3 lps;
  lps.col(0) = row_dir * spacing_i, lps.col(1) = col_dir * spacing_j, lps.col(2) = step;
  const Mat3 to_ras = Vec3(-1, -1, 1).asDiagonal();
  v.linear = to_ras * lps * 1e-3;
  v.origin = to_ras * slices[order.front()].position * 1e-3;
  v.values.reserve(static_cast<std::size_t>(v.count()));
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::vector<float>& here = pixels[order[k]];
    v.values.insert(v.values.end(), here.begin(), here.end());
    const std::int64_t n = steps_to_next[k];
    if (n < 2 || k + 1 == order.size()) continue;
    const std::vector<float>& next = pixels[order[k + 1]];
    for (std::int64_t t = 1; t < n; ++t) {  // the missing slices, linearly between their neighbours
      const float b = static_cast<float>(t) / static_cast<float>(n), a = 1.0f - b;
      for (std::size_t p = 0; p < here.size(); ++p) v.values.push_back(a * here[p] + b * next[p]);
    }
    v.notes.push_back(std::to_string(n - 1) + " missing slice(s) after " + std::filesystem::path(slices[order[k]].file).filename().string() +
                      " filled by linear interpolation (\"allow_gaps\")");
  }
  return v;
}

// A DICOM file (preamble, "DICM", then the file meta group 0002 in explicit VR little endian) cut
// off before its meta group ends. GDCM asserts on some of these, which names no file, so they are
// found here, in lapsph's own process, first. Empty when the framing is whole or the file is not
// Part 10 (left to GDCM).
std::string cut_part10_framing(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string head(132, '\0');
  if (!in.read(head.data(), 132) || head.compare(128, 4, "DICM") != 0) return {};
  std::uint64_t offset = 132;
  for (int element = 0; element < 64; ++element) {
    unsigned char e[12];
    if (!in.read(reinterpret_cast<char*>(e), 8))
      return element == 0 ? "cut off after the DICOM preamble (" + std::to_string(offset) + " bytes)"
                          : "cut off inside its file meta information (at byte " + std::to_string(offset) + ")";
    const unsigned group = e[0] | e[1] << 8u;
    if (group != 0x0002) return {};  // the meta group ended whole
    const std::string vr(reinterpret_cast<char*>(e) + 4, 2);
    std::uint64_t length = e[6] | e[7] << 8u, header = 8;
    if (vr == "OB" || vr == "OW" || vr == "OF" || vr == "SQ" || vr == "UT" || vr == "UN") {
      if (!in.read(reinterpret_cast<char*>(e) + 8, 4)) return "cut off inside its file meta information (at byte " + std::to_string(offset) + ")";
      length = e[8] | e[9] << 8u | e[10] << 16u | static_cast<std::uint64_t>(e[11]) << 24u;
      header = 12;
    }
    if (length == 0xffffffffu) return {};
    offset += header + length;
    in.seekg(static_cast<std::streamoff>(offset));
    if (in.peek() == std::char_traits<char>::eof()) return "cut off inside its file meta information (at byte " + std::to_string(offset) + ")";
  }
  return {};
}

// A data element whose length runs past the end of its file or of the item around it. GDCM sizes
// an element's buffer from the length it claims and zero-fills it before it reads the bytes: a
// 16 KB slice that claims 3.6 GB took 5 s and 2 GB before the decoder's time limit stopped it. So
// every element of a Part 10 file is walked here, in lapsph's own process, and one that claims
// more than the file holds is refused by its tag. Sequences and their items are walked into; the
// fragments of encapsulated (compressed) pixel data are checked one by one. Empty when every length
// fits, or when the file is deflated or big endian (left to GDCM, whose process is bounded by its
// time limit). A file without the Part 10 preamble is walked as a bare data set from its first byte,
// as GDCM reads it (a file beside the slices that is not one, a note, is not walked).
struct LengthCheck {
  std::string what;   // "" or why a length does not fit
  std::string tag;    // "(gggg,eeee)" of that element
};
class DicomLengthWalker {
 public:
  DicomLengthWalker(std::ifstream& in, std::uint64_t size) : in_(in), size_(size) {}
  LengthCheck check() {
    std::uint8_t head[4];
    if (!at(128, head, 4) || std::memcmp(head, "DICM", 4) != 0) {  // a bare data set, as GDCM reads one too
      walk(0, size_, 0, false);
      return found_;
    }
    // the file meta group: explicit VR little endian, its transfer syntax names the rest's
    std::uint64_t pos = 132;
    std::string syntax;
    for (int k = 0; k < 256; ++k) {
      std::uint8_t e[12];
      if (!at(pos, e, 8) || (e[0] | e[1] << 8) != 0x0002) break;
      std::uint64_t length = 0, header = 0;
      if (!explicit_header(pos, e, length, header) || length == kUndefined) return {};
      if (pos + header + length > size_) return past_end(tag_text(e), "the data element", pos, header, length, size_);
      if ((e[2] | e[3] << 8) == 0x0010 && length < 128) {
        syntax.resize(length);
        if (!at(pos + header, syntax.data(), length)) return {};
        while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
      }
      pos += header + length;
    }
    if (syntax == "1.2.840.10008.1.2.1.99" || syntax == "1.2.840.10008.1.2.2") return {};  // deflated, big endian
    explicit_ = syntax != "1.2.840.10008.1.2";
    walk(pos, size_, 0, false);
    return found_;
  }

 private:
  static constexpr std::uint64_t kUndefined = 0xffffffffu;
  static constexpr int kMaxDepth = 16;
  static constexpr std::int64_t kMaxElements = 1 << 20;  // past this the walk gives up (a file GDCM may judge)

  bool at(std::uint64_t pos, void* out, std::uint64_t n) {
    if (pos + n > size_) return false;
    in_.clear();
    in_.seekg(static_cast<std::streamoff>(pos));
    return static_cast<bool>(in_.read(static_cast<char*>(out), static_cast<std::streamsize>(n)));
  }
  static std::string tag_text(const std::uint8_t* e) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "(%04X,%04X)", static_cast<unsigned>(e[0] | e[1] << 8), static_cast<unsigned>(e[2] | e[3] << 8));
    return buf;
  }
  LengthCheck past_end(const std::string& tag, const char* what, std::uint64_t pos, std::uint64_t header, std::uint64_t length, std::uint64_t end) {
    return {std::string(what) + " at byte " + std::to_string(pos) + " claims " + std::to_string(length) + " bytes, but only " +
                std::to_string(end > pos + header ? end - pos - header : 0) + (end == size_ ? " are left in the file" : " are left in its item"),
            tag};
  }
  // explicit VR: 2-byte length, or 2 reserved bytes and a 4-byte length for the long VRs. Where the
  // two bytes are not a VR, GDCM reads the element as implicit VR (a 4-byte length), and so does this.
  bool explicit_header(std::uint64_t pos, std::uint8_t* e, std::uint64_t& length, std::uint64_t& header) {
    if (!std::isupper(e[4]) || !std::isupper(e[5])) {
      length = e[4] | e[5] << 8 | e[6] << 16 | static_cast<std::uint64_t>(e[7]) << 24, header = 8;
      return true;
    }
    static const char* const kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"};
    const bool long_vr = std::any_of(std::begin(kLong), std::end(kLong), [&](const char* v) { return e[4] == v[0] && e[5] == v[1]; });
    if (!long_vr) {
      length = e[6] | e[7] << 8, header = 8;
      return true;
    }
    if (!at(pos + 8, e + 8, 4)) return false;
    length = e[8] | e[9] << 8 | e[10] << 16 | static_cast<std::uint64_t>(e[11]) << 24, header = 12;
    return true;
  }
  // the elements in [pos, end), or up to the item delimiter when `until_delimiter`; returns where it stopped
  std::uint64_t walk(std::uint64_t pos, std::uint64_t end, int depth, bool until_delimiter) {
    while (found_.what.empty() && pos + 8 <= end && ++elements_ < kMaxElements) {
      std::uint8_t e[12];
      if (!at(pos, e, 8)) return end;
      const unsigned group = e[0] | e[1] << 8, element = e[2] | e[3] << 8;
      if (group == 0xfffe) {  // a delimiter: the item (or, misplaced, the sequence) ends here
        if (until_delimiter) return pos + 8;
        return end;  // misplaced: left to GDCM
      }
      std::uint64_t length = 0, header = 8;
      bool sequence = false;
      if (explicit_) {
        if (!explicit_header(pos, e, length, header)) return end;
        sequence = header == 12 && e[4] == 'S' && e[5] == 'Q';
      } else {
        length = e[4] | e[5] << 8 | e[6] << 16 | static_cast<std::uint64_t>(e[7]) << 24;
      }
      const std::uint64_t body = pos + header;
      if (length == kUndefined) {
        const bool pixels = group == 0x7fe0 && element == 0x0010;
        if (depth >= kMaxDepth) return end;
        pos = items(body, end, depth, pixels, tag_text(e));
        if (pos == kUndefined) return end;
        continue;
      }
      if (body + length > end) {
        found_ = past_end(tag_text(e), "the data element", pos, header, length, end);
        return end;
      }
      if (sequence && depth < kMaxDepth) items(body, body + length, depth, false, tag_text(e));
      pos = body + length;
    }
    return pos;
  }
  // a sequence's items (or the pixel data's fragments) from pos, to `end` or the sequence
  // delimiter; returns the position after it, or kUndefined to stop. A length that does not fit
  // is named by the element the items are in.
  std::uint64_t items(std::uint64_t pos, std::uint64_t end, int depth, bool fragments, const std::string& parent) {
    while (found_.what.empty() && pos + 8 <= end && ++elements_ < kMaxElements) {
      std::uint8_t e[8];
      if (!at(pos, e, 8)) return kUndefined;
      const unsigned group = e[0] | e[1] << 8, element = e[2] | e[3] << 8;
      const std::uint64_t length = e[4] | e[5] << 8 | e[6] << 16 | static_cast<std::uint64_t>(e[7]) << 24;
      if (group != 0xfffe) return kUndefined;  // not an item: left to GDCM
      if (element == 0xe0dd) return pos + 8;     // the sequence delimiter
      if (element != 0xe000) return kUndefined;
      if (length == kUndefined) {
        if (fragments) return kUndefined;
        pos = walk(pos + 8, end, depth + 1, true);
        continue;
      }
      if (pos + 8 + length > end) {
        found_ = past_end(parent, fragments ? "a fragment of the pixel data" : "an item of the sequence", pos, 8, length, end);
        return kUndefined;
      }
      if (!fragments) walk(pos + 8, pos + 8 + length, depth + 1, false);
      pos += 8 + length;
    }
    return pos;
  }

  std::ifstream& in_;
  std::uint64_t size_;
  bool explicit_ = true;
  std::int64_t elements_ = 0;
  LengthCheck found_;
};

LengthCheck element_past_end(const std::string& path) {
  if (is_companion_file(path)) return {};
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  if (ec || !in) return {};
  return DicomLengthWalker(in, size).check();
}

}  // namespace

Expected<Volume> read_dicom_series(const std::string& folder, const std::string& series_uid, bool allow_gaps) {
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec)) return bad_input(folder, "", "no such folder");
  std::uint64_t bytes = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
    std::error_code e;
    if (!entry.is_regular_file(e)) continue;
    bytes += entry.file_size(e);
    static const std::string kGapAdvice =
        ": a damaged slice would leave a gap in the series; replace it, or take it out of the folder and set \"allow_gaps\": true in the volume (lapsph prepare --allow-gaps) to fill its place by interpolation";
    if (const std::string cut = cut_part10_framing(entry.path().string()); !cut.empty())
      return bad_input(entry.path().string(), "", cut + kGapAdvice);
    if (const LengthCheck past = element_past_end(entry.path().string()); !past.what.empty())
      return bad_input(entry.path().string(), past.tag, past.what + kGapAdvice);
  }
  Decoded sent = run_isolated(folder, "GDCM", decode_time_limit(bytes), [&]() -> Decoded {
    auto volume = decode_dicom_series(folder, series_uid, allow_gaps);
    if (!volume) return volume.error();
    ByteWriter w;
    w.put_string(volume->file);
    w.put(volume->dims);
    w.put(volume->linear);
    w.put(volume->origin);
    w.put_vector(volume->values);
    w.put(static_cast<std::uint64_t>(volume->notes.size()));
    for (const std::string& note : volume->notes) w.put_string(note);
    return w.bytes;
  }, decode_memory_limit(bytes));
  if (!sent) return sent.error();
  Volume v;
  ByteReader r(*sent);
  std::uint64_t notes = 0;
  bool whole = r.get_string(v.file) && r.get(v.dims) && r.get(v.linear) && r.get(v.origin) && r.get_vector(v.values) && r.get(notes) &&
               notes <= static_cast<std::uint64_t>(v.dims[2]);
  for (std::uint64_t k = 0; whole && k < notes; ++k) whole = r.get_string(v.notes.emplace_back());
  if (!whole || !r.done() || v.values.size() != static_cast<std::size_t>(v.count()))
    return internal_error(folder, "the series did not come back whole from the GDCM decoder");
  return v;
}

Status copy_dicom_slice(const std::string& in, const std::string& out, const DicomCopy& how) {
  gdcm::ImageReader reader;
  reader.SetFileName(in.c_str());
  if (!reader.Read()) return bad_input(in, "", "not a readable DICOM image");
  gdcm::ImageChangeTransferSyntax change;
  if (how.jpeg_ls) {
    change.SetTransferSyntax(gdcm::TransferSyntax::JPEGLSLossless);
  } else {
    change.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
  }
  change.SetInput(reader.GetImage());
  if (!change.Change()) return internal_error(in, "GDCM could not change the transfer syntax");
  gdcm::Anonymizer edit;
  edit.SetFile(reader.GetFile());
  // anonymised series (as TotalSegmentator's) carry empty UIDs, which GDCM will not write
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  if (!ds.FindDataElement(gdcm::Tag(0x0008, 0x0016)) || !ds.GetDataElement(gdcm::Tag(0x0008, 0x0016)).GetByteValue())
    edit.Replace(gdcm::Tag(0x0008, 0x0016), "1.2.840.10008.5.1.4.1.1.2");  // CT Image Storage
  if (!how.series_uid.empty() && !edit.Replace(kSeriesUid, how.series_uid.c_str()))
    return internal_error(in, "could not set SeriesInstanceUID");
  gdcm::ImageWriter writer;
  writer.SetFileName(out.c_str());
  writer.SetFile(reader.GetFile());
  writer.SetImage(change.GetOutput());
  if (!writer.Write()) return internal_error(out, "could not be written");
  return Ok{};
}

}  // namespace lapsph
