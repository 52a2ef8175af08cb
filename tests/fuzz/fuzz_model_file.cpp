// Fuzz harness: model files (.lapm, src/organ/model_file.cpp). The trailing checksum would stop
// almost every mutant at the first check, so the harness appends the right checksum to the input
// itself half of the time (first byte odd): the parser behind it is fuzzed too.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz_input.h"
#include "lapsph/engine/hash.h"
#include "lapsph/organ/prepare.h"

namespace {

// the input with the FNV-1a checksum of its bytes appended, as write_prepared ends a file
std::vector<std::uint8_t> with_model_checksum(const std::uint8_t* data, std::size_t size) {
  lapsph::Fnv1a h;
  h.mix(data, size);
  std::vector<std::uint8_t> out(data, data + size);
  for (int b = 0; b < 8; ++b) out.push_back(static_cast<std::uint8_t>(h.value >> (8 * b)));
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  std::string path;
  if (data[0] & 1) {
    const std::vector<std::uint8_t> body = with_model_checksum(data + 1, size - 1);
    path = lapsph::fuzz::write_input("in.lapm", body.data(), body.size());
  } else {
    path = lapsph::fuzz::write_input("in.lapm", data + 1, size - 1);
  }
  auto organ = lapsph::read_prepared(path);
  if (!organ) (void)organ.error().what();
  return 0;
}
