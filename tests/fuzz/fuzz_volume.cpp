// Fuzz harness: the volume readers. The first byte picks the format by its file name (NIfTI,
// gzipped NIfTI, NRRD, MetaImage); the rest is the file. Every reader must return a volume or an
// error naming the field, whatever the header claims.
#include <cstdint>
#include <string>

#include "fuzz_input.h"
#include "lapsph/organ/volume.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kNames[] = {"in.nii", "in.nii.gz", "in.nrrd", "in.mha", "in.mhd"};
  const std::string path = lapsph::fuzz::write_input(kNames[data[0] % 5], data + 1, size - 1);
  auto volume = lapsph::read_volume(path);
  if (volume && volume->count() > 0) (void)volume->values.at(static_cast<std::size_t>(volume->count() - 1));
  if (!volume) (void)volume.error().what();
  return 0;
}
