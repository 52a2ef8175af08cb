// Decoders in a child process (see include/lapsph/organ/isolate.h).
//
// The child runs the decoder, writes one message to the pipe and leaves with _exit (no atexit
// handlers, no flushing of the parent's buffers, no leak report for the decoder's allocations):
//   u8 1, then the result's bytes      the decoder's result
//   u8 0, u8 kind, file, path, message its error (strings as u64 length + bytes)
// The parent reads until the pipe closes or the time limit passes, then reaps the child: a child
// killed by a signal, or one that sent no whole message, is the decoder's crash.
#include "lapsph/organ/isolate.h"

#include <poll.h>
#include <sys/resource.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <new>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace lapsph {
namespace {

void write_all(int fd, const std::string& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

// this process may map `extra` bytes beyond what it has mapped now (its libraries, the parent's heap)
void limit_address_space(std::uint64_t extra) {
  std::uint64_t pages = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    unsigned long long size = 0;
    if (std::fscanf(f, "%llu", &size) == 1) pages = size;
    std::fclose(f);
  }
  rlimit now{};
  if (pages == 0 || ::getrlimit(RLIMIT_AS, &now) != 0) return;
  const std::uint64_t want = pages * static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE)) + extra;
  if (now.rlim_max != RLIM_INFINITY && want > now.rlim_max) return;  // a tighter limit stands
  if (now.rlim_cur != RLIM_INFINITY && want > now.rlim_cur) return;
  now.rlim_cur = want;
  ::setrlimit(RLIMIT_AS, &now);
}

std::string signal_text(int sig) {
  const char* name = sigabbrev_np(sig);
  return "signal " + std::to_string(sig) + (name ? std::string(", SIG") + name : "");
}

}  // namespace

bool ByteReader::take(void* out, std::size_t n) {
  if (n > bytes_.size() - at_) return false;
  std::memcpy(out, bytes_.data() + at_, n);
  at_ += n;
  return true;
}

double decode_time_limit(std::uint64_t bytes) {
  if (const char* set = std::getenv("LAPSPH_DECODE_TIMEOUT")) {  // seconds: the fuzz runs make hangs cheap with it
    char* end = nullptr;
    const double t = std::strtod(set, &end);
    if (end != set && t > 0.0 && std::isfinite(t)) return t;
  }
  return 5.0 + 2.0 * static_cast<double>(bytes) / 1e6;
}

std::uint64_t decode_memory_limit(std::uint64_t bytes) { return (std::uint64_t{1} << 30) + 16 * bytes; }

Decoded run_isolated(const std::string& file, const char* decoder, double timeout_s, const std::function<Decoded()>& decode,
                     std::uint64_t memory_bytes) {
  int fds[2];
  if (::pipe(fds) != 0) return internal_error(file, std::string("cannot make a pipe for the ") + decoder + " decoder: " + std::strerror(errno));
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(fds[0]), ::close(fds[1]);
    return internal_error(file, std::string("cannot start the ") + decoder + " decoder's process: " + std::strerror(errno));
  }
  if (child == 0) {  // the child: decode, send, leave
    ::close(fds[0]);
    // a crash is the child's own death, reported by the parent: not a sanitizer's or a fuzzer's
    // handler inherited from the parent
    for (int sig : {SIGABRT, SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGALRM, SIGTERM, SIGINT}) ::signal(sig, SIG_DFL);
    if (memory_bytes > 0 && !kAddressSanitizer) limit_address_space(memory_bytes);
    ByteWriter out;
    try {
      Decoded r = decode();
      if (r) {
        out.put<std::uint8_t>(1);
        out.bytes += *r;
      } else {
        out.put<std::uint8_t>(0);
        out.put<std::uint8_t>(static_cast<std::uint8_t>(r.error().kind));
        out.put_string(r.error().file), out.put_string(r.error().path), out.put_string(r.error().message);
      }
    } catch (const std::bad_alloc&) {
      out = {};
      out.put<std::uint8_t>(0);
      out.put<std::uint8_t>(static_cast<std::uint8_t>(ErrorKind::kBadInput));
      out.put_string(file), out.put_string("");
      out.put_string(std::string("could not be decoded: ") + decoder + " needed more than the " + std::to_string(memory_bytes >> 20) +
                     " MB it may use for it (a header that claims more data than the file holds?)");
    } catch (const std::exception& e) {
      out = {};
      out.put<std::uint8_t>(0);
      out.put<std::uint8_t>(static_cast<std::uint8_t>(ErrorKind::kBadInput));
      out.put_string(file), out.put_string(""), out.put_string(std::string("the ") + decoder + " decoder failed: " + e.what());
    }
    write_all(fds[1], out.bytes);
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string bytes;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) { timed_out = true; break; }
    pollfd p{fds[0], POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 1000)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) continue;
    char buf[1 << 16];
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // the child closed the pipe: done
    bytes.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(child, SIGKILL);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {}
  if (timed_out)
    return bad_input(file, "", std::string("could not be decoded: ") + decoder + " did not finish within " + format_number(timeout_s, 3) +
                                   " s (a file that makes the decoder loop)");
  if (WIFSIGNALED(status))
    return bad_input(file, "", std::string("could not be decoded: ") + decoder + " crashed on it (" + signal_text(WTERMSIG(status)) +
                                   "); the file is damaged or not what its name says");
  ByteReader in(bytes);
  std::uint8_t ok = 0;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || !in.get(ok))
    return bad_input(file, "", std::string("could not be decoded: ") + decoder + " stopped without a result (exit status " +
                                   std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
  if (ok == 1) return bytes.substr(1);
  std::uint8_t kind = 0;
  Error e;
  if (!in.get(kind) || !in.get_string(e.file) || !in.get_string(e.path) || !in.get_string(e.message))
    return internal_error(file, std::string("the ") + decoder + " decoder's error did not come back whole");
  e.kind = static_cast<ErrorKind>(kind);
  return e;
}

}  // namespace lapsph
