// Volume files: NIfTI-1/2 (read and write), NRRD and MetaImage (read). zlib is used here and nowhere else.
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "lapsph/organ/volume.h"

namespace lapsph {
namespace {

constexpr double kMillimetre = 1e-3;

std::string num(double v) { return format_number(v); }

template <class T>
T get(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

class GzFile {
 public:
  explicit GzFile(const std::string& path, const char* mode) : f_(gzopen(path.c_str(), mode)) {}
  ~GzFile() {
    if (f_) gzclose(f_);
  }
  GzFile(const GzFile&) = delete;
  GzFile& operator=(const GzFile&) = delete;
  bool ok() const { return f_ != nullptr; }
  // Reads up to n bytes; returns how many were read, or -1 on a corrupt stream.
  long long read(void* out, std::size_t n) {
    std::size_t done = 0;
    while (done < n) {
      const unsigned chunk = static_cast<unsigned>(std::min<std::size_t>(n - done, 1u << 30));
      const int r = gzread(f_, static_cast<char*>(out) + done, chunk);
      if (r < 0) return -1;
      if (r == 0) break;
      done += static_cast<std::size_t>(r);
    }
    return static_cast<long long>(done);
  }
  bool write(const void* data, std::size_t n) { return gzwrite(f_, data, static_cast<unsigned>(n)) == static_cast<int>(n); }
  bool compressed() const { return gzdirect(f_) == 0; }  // a gzip stream (a plain file reads through)

 private:
  gzFile f_;
};

// Bytes per voxel and a converter to float for a NIfTI datatype code, or 0 when unsupported.
int datatype_bytes(int code) {
  switch (code) {
    case 2: case 256: return 1;     // uint8, int8
    case 4: case 512: return 2;     // int16, uint16
    case 8: case 16: case 768: return 4;  // int32, float32, uint32
    case 64: return 8;              // float64
  }
  return 0;
}

float voxel_value(const unsigned char* p, int code) {
  switch (code) {
    case 2: return static_cast<float>(*p);
    case 256: return static_cast<float>(static_cast<std::int8_t>(*p));
    case 4: return static_cast<float>(get<std::int16_t>(p));
    case 512: return static_cast<float>(get<std::uint16_t>(p));
    case 8: return static_cast<float>(get<std::int32_t>(p));
    case 768: return static_cast<float>(get<std::uint32_t>(p));
    case 16: return get<float>(p);
    case 64: return static_cast<float>(get<double>(p));
  }
  return 0.0f;
}

// Unit quaternion (b, c, d) with a = sqrt(1 - b^2 - c^2 - d^2) -> rotation matrix (NIfTI-1 standard).
Mat3 quaternion_rotation(double b, double c, double d) {
  const double a = std::sqrt(std::max(0.0, 1.0 - (b * b + c * c + d * d)));
  Mat3 R;
  R << a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c),
       2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b),
       2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b;
  return R;
}

// Inflates a gzip or zlib stream held in memory, up to `limit` bytes (what the header declares: more
// is never needed, so a stream that inflates far past it costs nothing); false when it is corrupt or
// cut short before the limit.
bool gunzip(const unsigned char* data, std::size_t size, std::vector<unsigned char>& out, std::size_t limit) {
  z_stream z{};
  if (inflateInit2(&z, 32 + MAX_WBITS) != Z_OK) return false;  // 32: detect the gzip or zlib header
  z.next_in = const_cast<unsigned char*>(data);
  z.avail_in = static_cast<uInt>(size);
  unsigned char buf[1 << 16];
  int r = Z_OK;
  while (r == Z_OK) {
    z.next_out = buf;
    z.avail_out = sizeof buf;
    r = inflate(&z, Z_NO_FLUSH);
    out.insert(out.end(), buf, buf + (sizeof buf - z.avail_out));
    if (out.size() >= limit) break;
    if (r == Z_BUF_ERROR && z.avail_in == 0) break;  // input ended before the stream did
  }
  inflateEnd(&z);
  if (out.size() >= limit) return out.resize(limit), true;
  return r == Z_STREAM_END;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

// "(1.5,0,0) (0,1.5,0)" or "1 2 3" -> numbers
std::vector<double> numbers_in(const std::string& s) {
  std::string t = s;
  for (char& c : t)
    if (c == '(' || c == ')' || c == ',') c = ' ';
  std::istringstream in(t);
  std::vector<double> v;
  for (std::string w; in >> w;) {
    try {
      v.push_back(std::stod(w));
    } catch (...) {
      v.push_back(std::nan(""));
    }
  }
  return v;
}

// Three positive sizes whose product, computed without overflow, is at most kMaxVolumeVoxels.
Status check_dims(const std::string& path, const std::string& key, const std::array<std::int64_t, 3>& dims) {
  std::int64_t total = 1;
  for (std::int64_t d : dims)
    if (d < 1 || __builtin_mul_overflow(total, d, &total) || total > kMaxVolumeVoxels)
      return bad_input(path, key, "the header claims " + std::to_string(dims[0]) + " x " + std::to_string(dims[1]) + " x " +
                                      std::to_string(dims[2]) + " voxels, more than the limit of 2^30 (4 GiB of voxel values)");
  return Ok{};
}

// "4 3 2" -> the volume's dims, refused unless three positive whole numbers within check_dims.
Status parse_sizes(const std::string& path, const char* key, const std::string& text, Volume& v) {
  const std::vector<double> n = numbers_in(text);
  if (n.size() != 3) return bad_input(path, key, "expected 3 sizes, found \"" + text.substr(0, 80) + "\"");
  for (int k = 0; k < 3; ++k) {
    if (!(n[k] >= 1) || n[k] != std::floor(n[k])) return bad_input(path, key, "expected positive whole sizes, found \"" + text.substr(0, 80) + "\"");
    // above the limit the cast could overflow: refuse it here, with the sizes as written
    if (n[k] > static_cast<double>(kMaxVolumeVoxels))
      return bad_input(path, key, "the header claims sizes \"" + text.substr(0, 80) + "\", more than the limit of 2^30 voxels (4 GiB of voxel values)");
    v.dims[k] = static_cast<std::int64_t>(n[k]);
  }
  return check_dims(path, key, v.dims);
}

// A detached data file: a regular file (not a device such as /dev/zero, not a folder), read whole.
Status read_data_file(const std::string& path, const char* key, const std::string& file, std::string& payload) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) return bad_input(path, key, file + " is not a regular file");
  std::ifstream d(file, std::ios::binary);
  if (!d) return bad_input(path, key, "cannot read " + file);
  payload.assign((std::istreambuf_iterator<char>(d)), std::istreambuf_iterator<char>());
  return Ok{};
}

// Bytes of voxel data the dims need (check_dims keeps this within 8 GiB).
std::size_t voxel_bytes(const Volume& v, int bytes_per) { return static_cast<std::size_t>(v.count()) * static_cast<std::size_t>(bytes_per); }

// The decoded voxel bytes -> v.values, refused when there are fewer than the dims need.
Status fill_voxels(const std::string& path, const std::vector<unsigned char>& raw, int datatype, int bytes_per, Volume& v) {
  const std::size_t want = voxel_bytes(v, bytes_per);
  if (raw.size() < want)
    return bad_input(path, "", "truncated: expected " + std::to_string(want) + " bytes of voxel data, found " + std::to_string(raw.size()));
  v.values.resize(static_cast<std::size_t>(v.count()));
  for (std::int64_t i = 0; i < v.count(); ++i) v.values[static_cast<std::size_t>(i)] = voxel_value(raw.data() + i * bytes_per, datatype);
  return Ok{};
}

}  // namespace

// NRRD (teem.sourceforge.net/nrrd/format.html): a text header ("NRRD000N", then "field: value"
// lines, a blank line), then the data, attached or in a "data file". Supported: 3-D scalar volumes,
// encodings raw and gzip, little endian, "space directions" and "space origin" in a RAS or LPS space
// (LPS is converted), or "spacings" alone.
Expected<std::string> read_file_maybe_gzip(const std::string& path, std::uint64_t limit) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return bad_input(path, "", "expected a file, found a directory");
  GzFile f(path, "rb");
  if (!f.ok()) return bad_input(path, "", "cannot be opened for reading");
  std::string out;
  char buf[1 << 16];
  for (;;) {
    const long long n = f.read(buf, sizeof buf);
    if (n < 0) return bad_input(path, "", "the gzip stream is corrupt");
    if (n == 0) break;
    if (out.size() + static_cast<std::uint64_t>(n) > limit)
      return bad_input(path, "", (f.compressed() ? "inflates to more than " : "holds more than ") + std::to_string(limit) + " bytes");
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

Expected<Volume> read_nrrd(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return bad_input(path, "", "no such file");
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.rfind("NRRD000", 0) != 0) return bad_input(path, "magic", "expected \"NRRD000N\" on the first line");
  std::map<std::string, std::string> field;
  std::size_t at = bytes.find('\n');
  std::size_t data_start = std::string::npos;
  while (at != std::string::npos && at + 1 < bytes.size()) {
    const std::size_t end = bytes.find('\n', at + 1);
    const std::string line = trim(bytes.substr(at + 1, (end == std::string::npos ? bytes.size() : end) - at - 1));
    if (line.empty()) { data_start = end == std::string::npos ? bytes.size() : end + 1; break; }
    if (line[0] != '#') {
      const auto colon = line.find(':');
      if (colon != std::string::npos) field[trim(line.substr(0, colon))] = trim(line.substr(colon + (line.compare(colon, 2, ":=") == 0 ? 2 : 1)));
    }
    at = end;
  }
  auto need = [&](const char* key) -> Expected<std::string> {
    auto it = field.find(key);
    if (it == field.end()) return bad_input(path, key, "missing; this field is required");
    return it->second;
  };
  Volume v;
  v.file = path;
  auto dimension = need("dimension");
  if (!dimension) return dimension.error();
  if (*dimension != "3") return bad_input(path, "dimension", "expected 3, found " + *dimension);
  auto sizes = need("sizes");
  if (!sizes) return sizes.error();
  if (Status st = parse_sizes(path, "sizes", *sizes, v); !st) return st.error();
  auto type = need("type");
  if (!type) return type.error();
  const std::map<std::string, int> types = {{"uchar", 2}, {"unsigned char", 2}, {"uint8", 2}, {"signed char", 256}, {"int8", 256},
                                            {"short", 4}, {"int16", 4}, {"signed short", 4}, {"ushort", 512}, {"unsigned short", 512},
                                            {"uint16", 512}, {"int", 8}, {"int32", 8}, {"signed int", 8}, {"uint", 768}, {"unsigned int", 768},
                                            {"uint32", 768}, {"float", 16}, {"double", 64}};
  auto t = types.find(*type);
  if (t == types.end()) return bad_input(path, "type", "unsupported type \"" + *type + "\"");
  const int datatype = t->second, bytes_per = datatype_bytes(datatype);
  if (bytes_per > 1 && field.count("endian") && field["endian"] != "little")
    return bad_input(path, "endian", "expected little, found " + field["endian"]);
  // geometry, in mm
  if (field.count("space directions")) {
    const std::vector<double> d = numbers_in(field["space directions"]);
    if (d.size() != 9) return bad_input(path, "space directions", "expected three 3-vectors, found \"" + field["space directions"] + "\"");
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) v.linear(r, c) = d[static_cast<std::size_t>(3 * c + r)];
    if (field.count("space origin")) {
      const std::vector<double> o = numbers_in(field["space origin"]);
      if (o.size() != 3) return bad_input(path, "space origin", "expected a 3-vector, found \"" + field["space origin"] + "\"");
      v.origin = Vec3(o[0], o[1], o[2]);
    }
    const std::string space = field.count("space") ? field["space"] : "right-anterior-superior";
    if (space == "left-posterior-superior" || space == "LPS") {
      v.linear.row(0) *= -1, v.linear.row(1) *= -1, v.origin.x() *= -1, v.origin.y() *= -1;
    } else if (space != "right-anterior-superior" && space != "RAS") {
      return bad_input(path, "space", "expected right-anterior-superior or left-posterior-superior, found \"" + space + "\"");
    }
  } else if (field.count("spacings")) {
    const std::vector<double> sp = numbers_in(field["spacings"]);
    if (sp.size() != 3) return bad_input(path, "spacings", "expected 3 spacings, found \"" + field["spacings"] + "\"");
    v.linear = Vec3(sp[0], sp[1], sp[2]).asDiagonal();
  }
  for (int c = 0; c < 3; ++c)
    if (!(v.linear.col(c).norm() > 0.0) || !v.linear.col(c).allFinite())
      return bad_input(path, field.count("space directions") ? "space directions" : "spacings",
                       "voxel axis " + std::to_string(c) + " has zero, negative or non-finite length");
  if (!(std::abs(v.linear.determinant()) > 0.0)) return bad_input(path, "space directions", "the voxel axes are degenerate");
  v.linear *= kMillimetre;
  v.origin *= kMillimetre;
  // data
  std::string payload;
  if (field.count("data file")) {
    const auto file = (std::filesystem::path(path).parent_path() / field["data file"]).string();
    if (Status st = read_data_file(path, "data file", file, payload); !st) return st.error();
  } else {
    if (data_start == std::string::npos) return bad_input(path, "", "truncated: the header has no blank line, so no data follows");
    payload = bytes.substr(data_start);
  }
  const std::string encoding = field.count("encoding") ? field["encoding"] : "raw";
  std::vector<unsigned char> raw;
  if (encoding == "gzip" || encoding == "gz") {
    if (!gunzip(reinterpret_cast<const unsigned char*>(payload.data()), payload.size(), raw, voxel_bytes(v, bytes_per)))
      return bad_input(path, "encoding", "the gzip data is corrupt or truncated");
  } else if (encoding == "raw") {
    raw.assign(payload.begin(), payload.end());
  } else {
    return bad_input(path, "encoding", "unsupported encoding \"" + encoding + "\" (expected raw or gzip)");
  }
  if (Status st = fill_voxels(path, raw, datatype, bytes_per, v); !st) return st.error();
  return v;
}

// MetaImage (.mhd header with a data file, or .mha with the data attached): "Key = Value" lines up
// to ElementDataFile. Supported: NDims 3, scalar element types, little endian, raw or zlib
// (CompressedData = True). Geometry is ITK's: Offset is voxel (0,0,0)'s centre, and the i-th triple
// of TransformMatrix is index axis i's direction, in the LPS frame (converted here to RAS).
Expected<Volume> read_metaimage(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return bad_input(path, "", "no such file");
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::map<std::string, std::string> field;
  std::size_t at = 0, data_start = std::string::npos;
  while (at < bytes.size()) {
    std::size_t end = bytes.find('\n', at);
    if (end == std::string::npos) end = bytes.size();
    const std::string line = trim(bytes.substr(at, end - at));
    at = end + 1;
    if (line.empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) return bad_input(path, "", "expected \"Key = Value\" header lines, found \"" + line.substr(0, 60) + "\"");
    const std::string key = trim(line.substr(0, eq));
    field[key] = trim(line.substr(eq + 1));
    if (key == "ElementDataFile") { data_start = std::min(at, bytes.size()); break; }
  }
  auto need = [&](const char* key) -> Expected<std::string> {
    auto it = field.find(key);
    if (it == field.end()) return bad_input(path, key, "missing; this field is required");
    return it->second;
  };
  auto data_file = need("ElementDataFile");
  if (!data_file) return data_file.error();
  if (field.count("ObjectType") && field["ObjectType"] != "Image")
    return bad_input(path, "ObjectType", "expected Image, found " + field["ObjectType"]);
  auto ndims = need("NDims");
  if (!ndims) return ndims.error();
  if (*ndims != "3") return bad_input(path, "NDims", "expected 3, found " + *ndims);
  if (field.count("ElementNumberOfChannels") && field["ElementNumberOfChannels"] != "1")
    return bad_input(path, "ElementNumberOfChannels", "expected 1 (a scalar volume), found " + field["ElementNumberOfChannels"]);
  for (const char* order : {"BinaryDataByteOrderMSB", "ElementByteOrderMSB"})
    if (field.count(order) && field[order] != "False" && field[order] != "false")
      return bad_input(path, order, "big-endian data is not supported (expected False)");
  Volume v;
  v.file = path;
  auto dims = need("DimSize");
  if (!dims) return dims.error();
  if (Status st = parse_sizes(path, "DimSize", *dims, v); !st) return st.error();
  auto type = need("ElementType");
  if (!type) return type.error();
  const std::map<std::string, int> types = {{"MET_UCHAR", 2},  {"MET_CHAR", 256}, {"MET_SHORT", 4},  {"MET_USHORT", 512},
                                            {"MET_INT", 8},    {"MET_UINT", 768}, {"MET_FLOAT", 16}, {"MET_DOUBLE", 64}};
  auto t = types.find(*type);
  if (t == types.end()) return bad_input(path, "ElementType", "unsupported type \"" + *type + "\"");
  const int datatype = t->second, bytes_per = datatype_bytes(datatype);
  Vec3 spacing = Vec3::Ones();
  const char* spacing_key = field.count("ElementSpacing") ? "ElementSpacing" : "ElementSize";
  if (field.count(spacing_key)) {
    const std::vector<double> sp = numbers_in(field[spacing_key]);
    if (sp.size() != 3) return bad_input(path, spacing_key, "expected 3 spacings, found \"" + field[spacing_key] + "\"");
    spacing = Vec3(sp[0], sp[1], sp[2]);
  }
  for (int a = 0; a < 3; ++a)
    if (!(spacing[a] > 0.0) || !std::isfinite(spacing[a]))
      return bad_input(path, spacing_key, "expected positive spacings, found \"" + field[spacing_key] + "\"");
  Mat3 direction = Mat3::Identity();
  for (const char* key : {"TransformMatrix", "Rotation", "Orientation"}) {
    if (!field.count(key)) continue;
    const std::vector<double> d = numbers_in(field[key]);
    if (d.size() != 9) return bad_input(path, key, "expected 9 numbers, found \"" + field[key] + "\"");
    for (int axis = 0; axis < 3; ++axis)
      for (int r = 0; r < 3; ++r) direction(r, axis) = d[static_cast<std::size_t>(3 * axis + r)];
    if (!(std::abs(direction.determinant()) > 1e-6)) return bad_input(path, key, "the voxel axes are degenerate");
    break;
  }
  for (const char* key : {"Offset", "Position", "Origin"}) {
    if (!field.count(key)) continue;
    const std::vector<double> o = numbers_in(field[key]);
    if (o.size() != 3 || !std::isfinite(o[0] + o[1] + o[2])) return bad_input(path, key, "expected a 3-vector, found \"" + field[key] + "\"");
    v.origin = Vec3(o[0], o[1], o[2]);
    break;
  }
  v.linear = direction * spacing.asDiagonal();
  v.linear.row(0) *= -1, v.linear.row(1) *= -1, v.origin.x() *= -1, v.origin.y() *= -1;  // LPS -> RAS
  v.linear *= kMillimetre;
  v.origin *= kMillimetre;
  std::string payload;
  if (*data_file == "LOCAL") {
    payload = bytes.substr(data_start);
  } else {
    const auto file = (std::filesystem::path(path).parent_path() / *data_file).string();
    if (Status st = read_data_file(path, "ElementDataFile", file, payload); !st) return st.error();
  }
  std::vector<unsigned char> raw;
  const bool compressed = field.count("CompressedData") && (field["CompressedData"] == "True" || field["CompressedData"] == "true");
  if (compressed) {
    if (!gunzip(reinterpret_cast<const unsigned char*>(payload.data()), payload.size(), raw, voxel_bytes(v, bytes_per)))
      return bad_input(path, "CompressedData", "the zlib data is corrupt or truncated");
  } else {
    raw.assign(payload.begin(), payload.end());
  }
  if (Status st = fill_voxels(path, raw, datatype, bytes_per, v); !st) return st.error();
  return v;
}

Expected<Volume> read_volume(const std::string& path, const std::string& series_uid, bool allow_gaps) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return read_dicom_series(path, series_uid, allow_gaps);
  if (!series_uid.empty()) return bad_input(path, "series", "a series UID applies only to a DICOM folder");
  if (allow_gaps) return bad_input(path, "allow_gaps", "applies only to a DICOM folder (a series of slice files)");
  const std::string name = std::filesystem::path(path).filename().string();
  auto ends = [&](const char* suffix) { const std::string s(suffix); return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0; };
  if (ends(".nrrd") || ends(".nhdr")) return read_nrrd(path);
  if (ends(".nii") || ends(".nii.gz")) return read_nifti(path);
  if (ends(".mhd") || ends(".mha")) return read_metaimage(path);
  return bad_input(path, "", "unknown volume format: expected .nii, .nii.gz, .nrrd, .nhdr, .mhd, .mha or a DICOM folder");
}

Expected<Volume> read_nifti(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return bad_input(path, "", "no such file");
  GzFile in(path, "rb");
  if (!in.ok()) return bad_input(path, "", "cannot be opened for reading");
  unsigned char h[540];
  const long long got = in.read(h, 348);
  if (got < 0) return bad_input(path, "", "corrupt compressed data in the header");
  if (got < 348) return bad_input(path, "header", "truncated: " + std::to_string(got) + " of 348 header bytes");

  Volume v;
  v.file = path;
  const std::int32_t sizeof_hdr = get<std::int32_t>(h);
  int datatype = 0;
  double pixdim[8], vox_offset = 0, slope = 0, inter = 0, quat[3], qoffset[3], srow[3][4];
  std::int64_t dim[8];
  int qform = 0, sform = 0;
  if (sizeof_hdr == 348) {  // NIfTI-1
    if (std::memcmp(h + 344, "n+1", 4) != 0 && std::memcmp(h + 344, "ni1", 4) != 0)
      return bad_input(path, "magic", "expected \"n+1\" (single-file NIfTI-1), found something else");
    for (int k = 0; k < 8; ++k) dim[k] = get<std::int16_t>(h + 40 + 2 * k), pixdim[k] = get<float>(h + 76 + 4 * k);
    datatype = get<std::int16_t>(h + 70);
    vox_offset = get<float>(h + 108);
    slope = get<float>(h + 112), inter = get<float>(h + 116);
    qform = get<std::int16_t>(h + 252), sform = get<std::int16_t>(h + 254);
    for (int k = 0; k < 3; ++k) quat[k] = get<float>(h + 256 + 4 * k), qoffset[k] = get<float>(h + 268 + 4 * k);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) srow[r][c] = get<float>(h + 280 + 16 * r + 4 * c);
  } else if (sizeof_hdr == 540) {  // NIfTI-2
    const long long more = in.read(h + 348, 540 - 348);
    if (more < 540 - 348) return bad_input(path, "header", "truncated: " + std::to_string(348 + std::max(0LL, more)) + " of 540 header bytes");
    if (std::memcmp(h + 4, "n+2", 4) != 0) return bad_input(path, "magic", "expected \"n+2\" (single-file NIfTI-2)");
    datatype = get<std::int16_t>(h + 12);
    for (int k = 0; k < 8; ++k) dim[k] = get<std::int64_t>(h + 16 + 8 * k), pixdim[k] = get<double>(h + 104 + 8 * k);
    vox_offset = static_cast<double>(get<std::int64_t>(h + 168));
    slope = get<double>(h + 176), inter = get<double>(h + 184);
    qform = get<std::int32_t>(h + 344), sform = get<std::int32_t>(h + 348);
    for (int k = 0; k < 3; ++k) quat[k] = get<double>(h + 352 + 8 * k), qoffset[k] = get<double>(h + 376 + 8 * k);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) srow[r][c] = get<double>(h + 400 + 32 * r + 8 * c);
  } else {
    return bad_input(path, "sizeof_hdr", "expected 348 (NIfTI-1) or 540 (NIfTI-2), found " + std::to_string(sizeof_hdr) +
                                             ": not a NIfTI file, or byte-swapped (big-endian files are not supported)");
  }

  if (dim[0] < 3 || dim[0] > 7) return bad_input(path, "dim[0]", "expected a 3-D volume (dim[0] 3..7), found " + std::to_string(dim[0]));
  for (int k = 4; k <= dim[0]; ++k)
    if (dim[k] > 1) return bad_input(path, "dim[" + std::to_string(k) + "]", "expected a single 3-D volume, found " + std::to_string(dim[k]) + " along dimension " + std::to_string(k));
  for (int k = 1; k <= 3; ++k) {
    if (dim[k] < 1) return bad_input(path, "dim[" + std::to_string(k) + "]", "expected a positive size, found " + std::to_string(dim[k]));
    v.dims[k - 1] = dim[k];
  }
  if (Status st = check_dims(path, "dim", v.dims); !st) return st.error();
  const int bytes = datatype_bytes(datatype);
  if (!bytes) return bad_input(path, "datatype", "unsupported datatype code " + std::to_string(datatype) + " (expected an integer or float scalar type)");
  for (int k = 1; k <= 3; ++k)
    if (!(pixdim[k] > 0.0) || !std::isfinite(pixdim[k]))
      return bad_input(path, "pixdim[" + std::to_string(k) + "]", "expected a positive voxel size in mm, found " + num(pixdim[k]));

  // voxel index -> RAS+ mm, then metres
  if (sform > 0) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) v.linear(r, c) = srow[r][c];
      v.origin[r] = srow[r][3];
    }
  } else if (qform > 0) {
    const double qfac = pixdim[0] < 0 ? -1.0 : 1.0;
    v.linear = quaternion_rotation(quat[0], quat[1], quat[2]) * Vec3(pixdim[1], pixdim[2], qfac * pixdim[3]).asDiagonal();
    v.origin = Vec3(qoffset[0], qoffset[1], qoffset[2]);
  } else {
    v.linear = Vec3(pixdim[1], pixdim[2], pixdim[3]).asDiagonal();
  }
  for (int c = 0; c < 3; ++c)
    if (!(v.linear.col(c).norm() > 0.0) || !v.linear.col(c).allFinite())
      return bad_input(path, sform > 0 ? "srow" : "pixdim", "voxel axis " + std::to_string(c) + " has zero or non-finite length");
  if (!(std::abs(v.linear.determinant()) > 0.0)) return bad_input(path, "srow", "the voxel axes are degenerate (zero volume)");
  v.linear *= kMillimetre;
  v.origin *= kMillimetre;

  // voxel data from vox_offset
  const std::int64_t header_bytes = sizeof_hdr;
  if (!std::isfinite(vox_offset) || vox_offset > static_cast<double>(std::int64_t{1} << 40))
    return bad_input(path, "vox_offset", "expected the byte offset of the voxel data, found " + num(vox_offset));
  if (vox_offset < header_bytes) vox_offset = static_cast<double>(header_bytes);
  const std::int64_t n = v.count();
  const std::size_t want = voxel_bytes(v, bytes);
  const auto offset = static_cast<std::uintmax_t>(vox_offset);
  // an uncompressed file must hold what its header claims; a compressed one is read in pieces, so
  // memory follows the data that is really there, not the claim
  const std::uintmax_t file_size = std::filesystem::file_size(path, ec);
  if (!in.compressed() && !ec && offset + want > file_size)
    return bad_input(path, "dim", "the header claims " + std::to_string(want) + " bytes of voxel data from byte " + std::to_string(offset) +
                                      ", but the file holds " + std::to_string(file_size) + " bytes");
  for (std::uintmax_t skipped = static_cast<std::uintmax_t>(header_bytes); skipped < offset;) {
    unsigned char buf[1 << 14];
    const std::size_t chunk = static_cast<std::size_t>(std::min<std::uintmax_t>(sizeof buf, offset - skipped));
    if (in.read(buf, chunk) != static_cast<long long>(chunk)) return bad_input(path, "vox_offset", "truncated before the voxel data starts");
    skipped += chunk;
  }
  std::vector<unsigned char> raw;
  long long read = 0;
  for (std::size_t chunk = std::min<std::size_t>(want, 16u << 20); static_cast<std::size_t>(read) < want;
       chunk = std::min<std::size_t>(want - static_cast<std::size_t>(read), 2 * chunk)) {
    raw.resize(static_cast<std::size_t>(read) + chunk);
    const long long got = in.read(raw.data() + read, chunk);
    if (got < 0) return bad_input(path, "", "corrupt compressed data (the gzip stream is damaged)");
    read += got;
    if (got < static_cast<long long>(chunk)) break;
  }
  if (static_cast<std::size_t>(read) < want)
    return bad_input(path, "", "truncated: expected " + std::to_string(want) + " bytes of voxel data for " + std::to_string(v.dims[0]) +
                                   "x" + std::to_string(v.dims[1]) + "x" + std::to_string(v.dims[2]) + " voxels, found " + std::to_string(read));
  const bool scaled = slope != 0.0 && std::isfinite(slope) && !(slope == 1.0 && inter == 0.0);
  v.values.resize(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    const float x = voxel_value(raw.data() + i * bytes, datatype);
    v.values[static_cast<std::size_t>(i)] = scaled ? static_cast<float>(slope * x + inter) : x;
  }
  return v;
}

Status write_nifti(const std::string& path, const Volume& v, std::int16_t datatype) {
  const int bytes = datatype_bytes(datatype);
  if (!bytes) return internal_error(path, "unsupported datatype");
  const bool gz = path.size() > 3 && path.substr(path.size() - 3) == ".gz";
  GzFile out(path, gz ? "wb6" : "wbT");
  if (!out.ok()) return internal_error(path, "cannot open for writing");
  unsigned char h[352] = {};
  auto put = [&](int at, auto value) { std::memcpy(h + at, &value, sizeof value); };
  put(0, std::int32_t{348});
  put(40, std::int16_t{3});
  for (int k = 0; k < 3; ++k) put(42 + 2 * k, static_cast<std::int16_t>(v.dims[k]));
  for (int k = 3; k < 7; ++k) put(42 + 2 * k, std::int16_t{1});
  put(70, datatype);
  put(72, static_cast<std::int16_t>(8 * bytes));
  put(76, 1.0f);
  const Vec3 sp = v.spacing() / kMillimetre;
  for (int k = 0; k < 3; ++k) put(80 + 4 * k, static_cast<float>(sp[k]));
  put(108, 352.0f);
  put(112, 1.0f);
  put(254, std::int16_t{2});
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) put(280 + 16 * r + 4 * c, static_cast<float>(v.linear(r, c) / kMillimetre));
    put(280 + 16 * r + 12, static_cast<float>(v.origin[r] / kMillimetre));
  }
  std::memcpy(h + 344, "n+1", 4);
  if (!out.write(h, sizeof h)) return internal_error(path, "write failed");
  std::vector<unsigned char> raw(static_cast<std::size_t>(v.count()) * static_cast<std::size_t>(bytes));
  for (std::int64_t i = 0; i < v.count(); ++i) {
    const float x = v.values[static_cast<std::size_t>(i)];
    unsigned char* p = raw.data() + i * bytes;
    switch (datatype) {
      case 2: *p = static_cast<unsigned char>(x); break;
      case 4: { const auto s = static_cast<std::int16_t>(x); std::memcpy(p, &s, 2); break; }
      case 8: { const auto s = static_cast<std::int32_t>(x); std::memcpy(p, &s, 4); break; }
      case 16: std::memcpy(p, &x, 4); break;
      default: return internal_error(path, "unsupported datatype for writing");
    }
  }
  if (!out.write(raw.data(), raw.size())) return internal_error(path, "write failed");
  return Ok{};
}

}  // namespace lapsph
