// The output folder: preparation and atomic file writes shared by the writers.
#include <filesystem>
#include <fstream>

#include "lapsph/app/output.h"
#include "lapsph/organ/prepare.h"
#include "output_files.h"

namespace fs = std::filesystem;

namespace lapsph {

Status prepare_output_dir(const std::string& dir) {
  std::error_code ec;
  if (dir.empty()) return bad_input("", "--out", "expected a folder, found an empty name");
  // a run removes its previous run's files from the folder: never from the root of the file system
  if (const fs::path full = fs::weakly_canonical(fs::absolute(dir, ec), ec); !ec && full == full.root_path())
    return bad_input(dir, "--out", "the root of the file system; give the run a folder of its own");
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) return bad_input(dir, "--out", "cannot create the output folder: " + (ec ? ec.message() : std::string("not a folder")));
  // a previous run's files would make this folder look finished: remove them first
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const bool ours = name == "summary.json" || name == "score.json" || name == "task.csv" || name == "frames.csv" || name == "probes.csv" ||
                      name == "particles.pvd" || name == "surfaces.pvd" || (name.rfind("frame_", 0) == 0 && e.path().extension() == ".png") ||
                      (name.rfind("particles_", 0) == 0 && e.path().extension() == ".vtu") ||
                      (name.rfind("surfaces_", 0) == 0 && e.path().extension() == ".vtp");
    if (ours && e.is_regular_file()) fs::remove(e.path(), ec);
  }
  const fs::path probe = fs::path(dir) / ".lapsph-write-test";
  {
    std::ofstream out(probe);
    if (!out) return bad_input(dir, "--out", "the output folder is not writable");
  }
  fs::remove(probe, ec);
  return Ok{};
}

}  // namespace lapsph
