// Images and video: PNG frames, MP4/AVI video, and image comparison for regression tests
// (`lapsph compare`). OpenCV is used in src/render/image_io.cpp and nowhere else.
#pragma once

#include <array>
#include <cstdint>

#include <memory>
#include <string>

#include "lapsph/render/render.h"

namespace lapsph {

Status write_png(const std::string& path, const Image& image);

using Rgb = std::array<std::uint8_t, 3>;

// One curve of a line plot: y against its own x, or against the plot's shared x when its x is
// empty, in an RGB colour; dashed for a limit line.
struct PlotSeries {
  std::string label;
  std::vector<double> y;
  Rgb rgb{0, 0, 0};
  std::vector<double> x;
  bool dashed = false;
};

// A line plot with axes, tick labels, a title and a legend (drawn with OpenCV).
Image plot_lines(const std::vector<double>& x, const std::vector<PlotSeries>& series, const std::string& title,
                 const std::string& x_label, const std::string& y_label, int width = 960, int height = 540);
// Points (x_k, y_k) of one series, drawn as markers, joined by a line where `joined` (a Pareto front);
// a series without a label has no legend entry.
struct ScatterSeries {
  std::string label;
  std::vector<double> x, y;
  std::array<std::uint8_t, 3> rgb{0, 0, 0};
  bool joined = false;
};
// A log-log scatter plot with decade grid lines, a title and a legend (drawn with OpenCV). Points
// that are not finite and positive are left out.
Image plot_loglog(const std::vector<ScatterSeries>& series, const std::string& title, const std::string& x_label,
                  const std::string& y_label, int width = 640, int height = 420);
// Images of the same width, one under the other.
Image stack_images(const std::vector<Image>& images);
// Images side by side on a white strip as tall as the tallest, `gap` pixels apart.
Image row_of_images(const std::vector<Image>& images, int gap = 8);
// `image` scaled to `width` pixels wide, its aspect kept (area averaging).
Image resize_image(const Image& image, int width);
// A white image with lines of text (a report's title block).
Image text_block(const std::vector<std::string>& lines, int width, double scale = 0.6);

// Drawing over an image, in pixels from the top left: a polyline, a numbered ring marker, a label
// on a white box.
void draw_polyline(Image& image, const std::vector<std::array<double, 2>>& points, Rgb rgb, int thickness = 2);
void draw_marker(Image& image, double x, double y, const std::string& label, Rgb rgb);
void draw_label(Image& image, int x, int y, const std::string& text, Rgb rgb = {0, 0, 0}, double scale = 0.5);

// PNG bytes in memory, and back.
Expected<std::string> encode_png(const Image& image);
Expected<Image> decode_png(const std::string& bytes);

Expected<Image> read_png(const std::string& path);

// Frames to a video file. ".mp4" asks for H.264 ("avc1"); where the OpenCV build cannot encode it,
// the video falls back to Motion-JPEG in an .avi next to it, and `note()` says so.
class VideoOutput {
 public:
  static Expected<std::unique_ptr<VideoOutput>> open(const std::string& path, double fps, int width, int height);
  ~VideoOutput();
  Status add(const Image& frame);
  const std::string& path() const { return path_; }    // the file actually written
  const std::string& codec() const { return codec_; }  // "H.264" or "MJPG"
  const std::string& note() const { return note_; }    // "" or why it fell back

  struct Impl;

 private:
  VideoOutput() = default;
  std::unique_ptr<Impl> impl_;
  std::string path_, codec_, note_;
};

struct ImageDifference {
  int max_abs = 0;                // largest channel difference, 0..255
  double fraction_differing = 0;  // pixels with any channel differing by more than the threshold
  double psnr_db = 0;             // infinity when identical
  double ssim = 1;                // mean structural similarity of the grey images (Wang et al. 2004)
  Image diff;                     // |A - B| per channel, scaled x4 to be visible
};

// A and B must have the same size. `threshold` is the channel difference a pixel may have and still
// count as the same.
Expected<ImageDifference> compare_images(const Image& a, const Image& b, int threshold = 0);

}  // namespace lapsph
