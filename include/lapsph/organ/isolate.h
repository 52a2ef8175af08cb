// Third-party decoders in a process of their own. GDCM asserts and assimp aborts or loops on some
// hostile files; a trainer must not go down with them. run_isolated runs a decoder in a child
// process (fork) that sends its result back through a pipe, so a decoder that crashes, aborts or
// runs past its time limit becomes an error that names the file, and its leaks end with the child.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "lapsph/engine/error.h"

namespace lapsph {

// Whether this build has AddressSanitizer. Its shadow memory reserves terabytes of address space, so
// run_isolated sets no memory limit there, and the tests of address-space limits skip.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif
#else
inline constexpr bool kAddressSanitizer = false;
#endif

// What a decoder sends back: bytes it wrote with ByteWriter, or its error.
using Decoded = Expected<std::string>;

// Runs `decode` in a child process and returns what it returned. `decoder` names the library for
// messages ("assimp", "GDCM"); the time limit is `timeout_s` seconds of wall time. With
// `memory_bytes` (0: none) the child may map that much beyond what it had when it started (not
// under AddressSanitizer, whose shadow takes terabytes): a decoder that sizes a buffer from a
// header that lies then fails to allocate it, an error naming the file, instead of filling memory.
Decoded run_isolated(const std::string& file, const char* decoder, double timeout_s, const std::function<Decoded()>& decode,
                     std::uint64_t memory_bytes = 0);

// The time limit for decoding `bytes` of input: 5 s, and 2 s more per MB (a CT series of 500 slices,
// 250 MB: 505 s); $LAPSPH_DECODE_TIMEOUT (seconds) replaces it.
double decode_time_limit(std::uint64_t bytes);

// The memory a decoder may use for `bytes` of input: 1 GiB and 16 bytes per byte (a CT series of
// 250 MB decodes to 0.5 GB of voxels, sent back as a copy: 5 GiB allowed).
std::uint64_t decode_memory_limit(std::uint64_t bytes);

// Plain little-endian serialisation for what a decoder sends back.
struct ByteWriter {
  std::string bytes;
  template <class T>
  void put(const T& v) { bytes.append(reinterpret_cast<const char*>(&v), sizeof v); }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    if (!v.empty()) bytes.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void put_string(const std::string& s) { put<std::uint64_t>(s.size()), bytes.append(s); }
};

// Reads what ByteWriter wrote; false once anything is missing.
class ByteReader {
 public:
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  template <class T>
  bool get(T& v) { return take(&v, sizeof v); }
  template <class T>
  bool get_vector(std::vector<T>& v) {
    std::uint64_t n = 0;
    if (!get(n) || n > (bytes_.size() - at_) / sizeof(T)) return false;
    v.resize(n);
    return n == 0 || take(v.data(), n * sizeof(T));
  }
  bool get_string(std::string& s) {
    std::uint64_t n = 0;
    if (!get(n) || n > bytes_.size() - at_) return false;
    s.assign(bytes_, at_, n);
    at_ += n;
    return true;
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  bool take(void* out, std::size_t n);
  const std::string& bytes_;
  std::size_t at_ = 0;
};

}  // namespace lapsph
