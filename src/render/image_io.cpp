// PNG, video and image comparison through OpenCV (see include/lapsph/render/image.h).
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <cmath>
#include <filesystem>
#include <cstdio>
#include <limits>

#include "lapsph/organ/prepare.h"
#include "lapsph/render/image.h"

namespace lapsph {
namespace {

cv::Mat to_bgr(const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<std::uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

Image from_bgr(const cv::Mat& bgr) {
  Image out;
  out.width = bgr.cols, out.height = bgr.rows;
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  out.rgb.assign(rgb.data, rgb.data + rgb.total() * 3);
  return out;
}

}  // namespace

Status write_png(const std::string& path, const Image& image) {
  // encoded in memory, then written by write_file_atomically, so a full disk is reported as one
  std::vector<unsigned char> png;
  try {
    if (!cv::imencode(".png", to_bgr(image), png)) return internal_error(path, "the PNG encoder failed");
  } catch (const cv::Exception& e) {
    return internal_error(path, std::string("the PNG encoder failed: ") + e.what());
  }
  return write_file_atomically(path, std::string(png.begin(), png.end()));
}

Image plot_lines(const std::vector<double>& x, const std::vector<PlotSeries>& series, const std::string& title,
                 const std::string& x_label, const std::string& y_label, int width, int height) {
  cv::Mat m(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 90, right = 20, top = 50, bottom = 60;
  double x0 = x.empty() ? 0.0 : x.front(), x1 = x.empty() ? 1.0 : x.back();
  double y0 = std::numeric_limits<double>::infinity(), y1 = -y0;
  for (const PlotSeries& s : series)
    for (double v : s.y)
      if (std::isfinite(v)) y0 = std::min(y0, v), y1 = std::max(y1, v);
  if (!(y1 > y0)) y0 -= 1.0, y1 += 1.0;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad, y1 += pad;
  if (!(x1 > x0)) x1 = x0 + 1.0;
  auto px = [&](double v) { return left + static_cast<int>(std::lround((v - x0) / (x1 - x0) * (width - left - right))); };
  auto py = [&](double v) { return height - bottom - static_cast<int>(std::lround((v - y0) / (y1 - y0) * (height - top - bottom))); };
  const cv::Scalar black(0, 0, 0), grey(210, 210, 210);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  for (int k = 0; k <= 5; ++k) {
    const double xv = x0 + (x1 - x0) * k / 5.0, yv = y0 + (y1 - y0) * k / 5.0;
    cv::line(m, {px(xv), top}, {px(xv), height - bottom}, grey, 1);
    cv::line(m, {left, py(yv)}, {width - right, py(yv)}, grey, 1);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", xv);
    cv::putText(m, buf, {px(xv) - 15, height - bottom + 20}, font, 0.45, black, 1, cv::LINE_AA);
    std::snprintf(buf, sizeof buf, "%.3g", yv);
    cv::putText(m, buf, {8, py(yv) + 5}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(m, {left, top}, {width - right, height - bottom}, black, 1);
  for (std::size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar c(series[s].rgb[2], series[s].rgb[1], series[s].rgb[0]);
    const std::size_t n = std::min(x.size(), series[s].y.size());
    for (std::size_t k = 1; k < n; ++k)
      if (std::isfinite(series[s].y[k - 1]) && std::isfinite(series[s].y[k]))
        cv::line(m, {px(x[k - 1]), py(series[s].y[k - 1])}, {px(x[k]), py(series[s].y[k])}, c, 1, cv::LINE_AA);
    const int ly = top + 22 + 22 * static_cast<int>(s);
    cv::line(m, {left + 15, ly - 5}, {left + 45, ly - 5}, c, 2, cv::LINE_AA);
    cv::putText(m, series[s].label, {left + 52, ly}, font, 0.5, black, 1, cv::LINE_AA);
  }
  cv::putText(m, title, {left, 30}, font, 0.6, black, 1, cv::LINE_AA);
  cv::putText(m, x_label, {width / 2 - 40, height - 15}, font, 0.5, black, 1, cv::LINE_AA);
  cv::putText(m, y_label, {8, top - 12}, font, 0.5, black, 1, cv::LINE_AA);
  return from_bgr(m);
}

Image plot_loglog(const std::vector<ScatterSeries>& series, const std::string& title, const std::string& x_label,
                  const std::string& y_label, int width, int height) {
  cv::Mat m(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 50, bottom = 55;
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  auto usable = [](double v) { return std::isfinite(v) && v > 0.0; };
  for (const ScatterSeries& s : series)
    for (std::size_t k = 0; k < std::min(s.x.size(), s.y.size()); ++k)
      if (usable(s.x[k]) && usable(s.y[k]))
        x0 = std::min(x0, std::log10(s.x[k])), x1 = std::max(x1, std::log10(s.x[k])), y0 = std::min(y0, std::log10(s.y[k])),
        y1 = std::max(y1, std::log10(s.y[k]));
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  x0 = std::floor(x0), x1 = std::max(x0 + 1, std::ceil(x1)), y0 = std::floor(y0), y1 = std::max(y0 + 1, std::ceil(y1));
  auto px = [&](double v) { return left + static_cast<int>(std::lround((std::log10(v) - x0) / (x1 - x0) * (width - left - right))); };
  auto py = [&](double v) { return height - bottom - static_cast<int>(std::lround((std::log10(v) - y0) / (y1 - y0) * (height - top - bottom))); };
  const cv::Scalar black(0, 0, 0), grey(210, 210, 210);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  char buf[32];
  for (double d = x0; d <= x1 + 1e-9; d += 1) {
    const double v = std::pow(10.0, d);
    cv::line(m, {px(v), top}, {px(v), height - bottom}, grey, 1);
    std::snprintf(buf, sizeof buf, "%g", v);
    cv::putText(m, buf, {std::min(px(v) - 12, width - 40), height - bottom + 20}, font, 0.45, black, 1, cv::LINE_AA);
  }
  for (double d = y0; d <= y1 + 1e-9; d += 1) {
    const double v = std::pow(10.0, d);
    cv::line(m, {left, py(v)}, {width - right, py(v)}, grey, 1);
    std::snprintf(buf, sizeof buf, "%g", v);
    cv::putText(m, buf, {6, py(v) + 5}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(m, {left, top}, {width - right, height - bottom}, black, 1);
  int legend = 0;
  for (std::size_t s = 0; s < series.size(); ++s) {
    const ScatterSeries& ss = series[s];
    const cv::Scalar c(ss.rgb[2], ss.rgb[1], ss.rgb[0]);
    std::vector<cv::Point> points;
    for (std::size_t k = 0; k < std::min(ss.x.size(), ss.y.size()); ++k)
      if (usable(ss.x[k]) && usable(ss.y[k])) points.push_back({px(ss.x[k]), py(ss.y[k])});
    for (std::size_t k = 0; k < points.size(); ++k) {
      cv::circle(m, points[k], 4, c, ss.joined ? cv::FILLED : 1, cv::LINE_AA);
      if (ss.joined && k > 0) cv::line(m, points[k - 1], points[k], c, 2, cv::LINE_AA);
    }
    if (ss.label.empty()) continue;
    const int ly = top + 20 + 20 * legend++;
    cv::circle(m, {width - right - 230, ly - 5}, 4, c, ss.joined ? cv::FILLED : 1, cv::LINE_AA);
    cv::putText(m, ss.label, {width - right - 220, ly}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::putText(m, title, {left, 22}, font, 0.55, black, 1, cv::LINE_AA);
  cv::putText(m, x_label, {width / 2 - 120, height - 12}, font, 0.45, black, 1, cv::LINE_AA);
  cv::putText(m, y_label, {6, top - 8}, font, 0.45, black, 1, cv::LINE_AA);
  return from_bgr(m);
}

Image stack_images(const std::vector<Image>& images) {
  Image out;
  for (const Image& i : images) {
    if (out.width == 0) out.width = i.width;
    if (i.width != out.width) continue;
    out.height += i.height;
    out.rgb.insert(out.rgb.end(), i.rgb.begin(), i.rgb.end());
  }
  return out;
}

Expected<Image> read_png(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return bad_input(path, "", "no such image");
  cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  if (m.empty()) return bad_input(path, "", "not a readable image");
  return from_bgr(m);
}

struct VideoOutput::Impl {
  cv::VideoWriter writer;
};

Expected<std::unique_ptr<VideoOutput>> VideoOutput::open(const std::string& path, double fps, int width, int height) {
  std::unique_ptr<VideoOutput> v(new VideoOutput);
  v->impl_ = std::make_unique<Impl>();
  const cv::Size size(width, height);
  const bool mp4 = std::filesystem::path(path).extension() == ".mp4";
  if (mp4 && v->impl_->writer.open(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('a', 'v', 'c', '1'), fps, size)) {
    v->path_ = path, v->codec_ = "H.264";
    return v;
  }
  std::string avi = path;
  if (mp4) avi = std::filesystem::path(path).replace_extension(".avi").string();
  if (!v->impl_->writer.open(avi, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, size) &&
      !v->impl_->writer.open(avi, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, size))
    return bad_input(path, "render.video", "no video encoder could open it (H.264 and Motion-JPEG both failed)");
  v->path_ = avi, v->codec_ = "MJPG";
  if (mp4) v->note_ = "H.264 is not available to this OpenCV build; wrote Motion-JPEG to " + std::filesystem::path(avi).filename().string() + " instead";
  return v;
}

VideoOutput::~VideoOutput() {
  if (impl_) impl_->writer.release();
}

Status VideoOutput::add(const Image& frame) {
  impl_->writer.write(to_bgr(frame));
  return Ok{};
}

Expected<ImageDifference> compare_images(const Image& a, const Image& b, int threshold) {
  if (a.width != b.width || a.height != b.height)
    return bad_input("", "", "the images differ in size: " + std::to_string(a.width) + "x" + std::to_string(a.height) + " and " +
                                 std::to_string(b.width) + "x" + std::to_string(b.height));
  const cv::Mat A = to_bgr(a), B = to_bgr(b);
  ImageDifference d;
  cv::Mat diff;
  cv::absdiff(A, B, diff);
  double lo = 0, hi = 0;
  cv::minMaxLoc(diff.reshape(1), &lo, &hi);
  d.max_abs = static_cast<int>(hi);
  cv::Mat per_pixel;
  cv::Mat channels[3];
  cv::split(diff, channels);
  per_pixel = cv::max(channels[0], cv::max(channels[1], channels[2]));
  d.fraction_differing = static_cast<double>(cv::countNonZero(per_pixel > threshold)) / static_cast<double>(per_pixel.total());
  const double mse = cv::norm(A, B, cv::NORM_L2SQR) / static_cast<double>(A.total() * 3);
  d.psnr_db = mse > 0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : std::numeric_limits<double>::infinity();
  // SSIM on grey images, 11x11 Gaussian windows with sigma 1.5, C1 = (0.01 L)^2, C2 = (0.03 L)^2
  cv::Mat ga, gb;
  cv::cvtColor(A, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(B, gb, cv::COLOR_BGR2GRAY);
  ga.convertTo(ga, CV_64F), gb.convertTo(gb, CV_64F);
  const double C1 = 6.5025, C2 = 58.5225;
  cv::Mat mu_a, mu_b, aa, bb, ab;
  cv::GaussianBlur(ga, mu_a, cv::Size(11, 11), 1.5);
  cv::GaussianBlur(gb, mu_b, cv::Size(11, 11), 1.5);
  cv::GaussianBlur(ga.mul(ga), aa, cv::Size(11, 11), 1.5);
  cv::GaussianBlur(gb.mul(gb), bb, cv::Size(11, 11), 1.5);
  cv::GaussianBlur(ga.mul(gb), ab, cv::Size(11, 11), 1.5);
  const cv::Mat mu_aa = mu_a.mul(mu_a), mu_bb = mu_b.mul(mu_b), mu_ab = mu_a.mul(mu_b);
  const cv::Mat num = (2 * mu_ab + C1).mul(2 * (ab - mu_ab) + C2);
  const cv::Mat den = (mu_aa + mu_bb + C1).mul((aa - mu_aa) + (bb - mu_bb) + C2);
  cv::Mat ssim_map;
  cv::divide(num, den, ssim_map);
  d.ssim = cv::mean(ssim_map)[0];
  cv::Mat visible;
  diff.convertTo(visible, CV_8UC3, 4.0);
  d.diff = from_bgr(visible);
  return d;
}

}  // namespace lapsph
