// Fuzz harness: a DICOM series of one slice, read through GDCM. The input is the slice file.
#include <cstdint>
#include <filesystem>
#include <string>

#include "fuzz_input.h"
#include "lapsph/organ/volume.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string folder = [] {
    auto d = lapsph::fuzz::scratch_dir() / "series";
    std::filesystem::create_directories(d);
    return d.string();
  }();
  lapsph::fuzz::write_input("series/slice.dcm", data, size);
  auto volume = lapsph::read_dicom_series(folder, "");
  if (volume && volume->count() > 0) (void)volume->values.at(static_cast<std::size_t>(volume->count() - 1));
  if (!volume) (void)volume.error().what();
  return 0;
}
