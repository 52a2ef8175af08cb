// Rendered frames as a run output: on each frame the renderer draws the state, and the image goes to
// frame_NNNNNN.png and to the video.
#include <cstdio>
#include <filesystem>

#include "lapsph/render/image.h"
#include "lapsph/app/output.h"
#include "lapsph/organ/prepare.h"  // write_file_atomically
#include "output_files.h"

namespace lapsph {

Expected<std::unique_ptr<FrameWriter>> FrameWriter::open(const BuiltScene& scene, const std::string& dir, Renderer& renderer, RenderInfo& info) {
  const Model& model = scene.model;
  const RunConfig& config = scene.config;
  std::unique_ptr<FrameWriter> w(new FrameWriter(dir, renderer, info));
  const RenderDesc& d = config.render;
  w->png_ = d.png;
  w->draws_grid_ = d.grid;
  info.rendered = true;
  info.gl_renderer = renderer.gl_renderer(), info.gl_version = renderer.gl_version();
  info.width = d.width, info.height = d.height;
  info.skinning = d.skinning == RenderDesc::kGpuSkinning ? "gpu" : "cpu";
  if (!d.video.empty()) {
    const double fps = 1.0 / (static_cast<double>(config.ticks_per_frame) * model.tick_dt);
    auto v = VideoOutput::open((std::filesystem::path(dir) / d.video).string(), fps, d.width, d.height);
    if (!v) return v.error();
    w->video_ = std::move(*v);
    info.video = std::filesystem::path(w->video_->path()).filename().string();
    info.video_codec = w->video_->codec(), info.video_note = w->video_->note();
  }
  return w;
}

Status FrameWriter::on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) {
  if (Status s = renderer_.render(scene, state, image_, found); !s) return s;
  const CameraPose pose = camera_pose(viewing_camera(scene.config.render), scene.model, state);
  std::string row = std::to_string(frame_count_++);
  row += ',', row += std::to_string(state.tick);
  row += ',', row += json_number(state_time(scene.model, state));
  for (const Vec3& v : {pose.eye, pose.forward, pose.up})
    for (int c = 0; c < 3; ++c) row += ',', row += json_number(v[c]);
  row += ',', row += json_number(pose.fov_rad * 180.0 / M_PI);
  frames_csv_ += row + '\n';
  info_.frame_seconds.push_back(renderer_.last_skin_seconds() + renderer_.last_upload_seconds() + renderer_.last_draw_seconds());
  info_.skin_seconds.push_back(renderer_.last_skin_seconds());
  info_.draw_seconds.push_back(renderer_.last_draw_seconds());
  if (png_) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06lld.png", static_cast<long long>(files_.size()));
    if (Status s = write_png((std::filesystem::path(dir_) / name).string(), image_); !s) return s;
    files_.push_back(name);
  }
  if (video_) return video_->add(image_);
  return Ok{};
}

FrameWriter::FrameWriter(std::string dir, Renderer& renderer, RenderInfo& info) : dir_(std::move(dir)), renderer_(renderer), info_(info) {}
FrameWriter::~FrameWriter() = default;

Status FrameWriter::finish() {
  video_.reset();
  return write_file_atomically((std::filesystem::path(dir_) / "frames.csv").string(),
                               "frame,tick,time,eye_x,eye_y,eye_z,forward_x,forward_y,forward_z,up_x,up_y,up_z,fov_deg\n" + frames_csv_);
}

}  // namespace lapsph
