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

Expected<std::string> encode_png(const Image& image) {
  std::vector<unsigned char> png;
  try {
    if (!cv::imencode(".png", to_bgr(image), png)) return internal_error("", "the PNG encoder failed");
  } catch (const cv::Exception& e) {
    return internal_error("", std::string("the PNG encoder failed: ") + e.what());
  }
  return std::string(png.begin(), png.end());
}

Expected<Image> decode_png(const std::string& bytes) {
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat m;
  try {
    m = cv::imdecode(raw, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return bad_input("", "", std::string("not a readable image: ") + e.what());
  }
  if (m.empty()) return bad_input("", "", "not a readable image");
  return from_bgr(m);
}

Status write_png(const std::string& path, const Image& image) {
  // encoded in memory, then written by write_file_atomically, so a full disk is reported as one
  auto png = encode_png(image);
  if (!png) return internal_error(path, png.error().what());
  return write_file_atomically(path, *png);
}

Image row_of_images(const std::vector<Image>& images, int gap) {
  int width = 0, height = 0;
  for (const Image& i : images) width += i.width + (width ? gap : 0), height = std::max(height, i.height);
  cv::Mat m(std::max(height, 1), std::max(width, 1), CV_8UC3, cv::Scalar(255, 255, 255));
  int x = 0;
  for (const Image& i : images) {
    if (i.width > 0 && i.height > 0) to_bgr(i).copyTo(m(cv::Rect(x, 0, i.width, i.height)));
    x += i.width + gap;
  }
  return from_bgr(m);
}

Image resize_image(const Image& image, int width) {
  if (image.width <= 0 || width <= 0) return image;
  const int height = std::max(1, static_cast<int>(std::lround(static_cast<double>(image.height) * width / image.width)));
  cv::Mat out;
  cv::resize(to_bgr(image), out, {width, height}, 0, 0, cv::INTER_AREA);
  return from_bgr(out);
}

Image text_block(const std::vector<std::string>& lines, int width, double scale) {
  const int line = static_cast<int>(std::lround(40 * scale)) + 4;
  cv::Mat m(line * static_cast<int>(lines.size()) + line / 2, width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (std::size_t k = 0; k < lines.size(); ++k)
    cv::putText(m, lines[k], {12, line * static_cast<int>(k + 1)}, cv::FONT_HERSHEY_SIMPLEX, k == 0 ? scale * 1.3 : scale, cv::Scalar(0, 0, 0),
                k == 0 ? 2 : 1, cv::LINE_AA);
  return from_bgr(m);
}

namespace {
// Draws into the image's own pixels (an RGB Mat over them: the colour is given as RGB).
cv::Mat pixels(Image& image) { return cv::Mat(image.height, image.width, CV_8UC3, image.rgb.data()); }
cv::Scalar scalar(Rgb c) { return cv::Scalar(c[0], c[1], c[2]); }
}  // namespace

void draw_polyline(Image& image, const std::vector<std::array<double, 2>>& points, Rgb rgb, int thickness) {
  cv::Mat m = pixels(image);
  for (std::size_t k = 1; k < points.size(); ++k)
    cv::line(m, {static_cast<int>(std::lround(points[k - 1][0])), static_cast<int>(std::lround(points[k - 1][1]))},
             {static_cast<int>(std::lround(points[k][0])), static_cast<int>(std::lround(points[k][1]))}, scalar(rgb), thickness, cv::LINE_AA);
}

void draw_marker(Image& image, double x, double y, const std::string& label, Rgb rgb) {
  cv::Mat m = pixels(image);
  const cv::Point at(static_cast<int>(std::lround(x)), static_cast<int>(std::lround(y)));
  cv::circle(m, at, 9, cv::Scalar(255, 255, 255), cv::FILLED, cv::LINE_AA);
  cv::circle(m, at, 9, scalar(rgb), 2, cv::LINE_AA);
  int base = 0;
  const cv::Size size = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &base);
  cv::putText(m, label, {at.x - size.width / 2, at.y + size.height / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
}

void draw_label(Image& image, int x, int y, const std::string& text, Rgb rgb, double scale) {
  cv::Mat m = pixels(image);
  int base = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  cv::rectangle(m, {x - 3, y - size.height - 4}, {x + size.width + 3, y + base + 1}, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::putText(m, text, {x, y}, cv::FONT_HERSHEY_SIMPLEX, scale, scalar(rgb), 1, cv::LINE_AA);
}

Image plot_lines(const std::vector<double>& x, const std::vector<PlotSeries>& series, const std::string& title,
                 const std::string& x_label, const std::string& y_label, int width, int height) {
  cv::Mat m(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 90, right = 20, top = 50, bottom = 60;
  auto xs = [&](const PlotSeries& s) -> const std::vector<double>& { return s.x.empty() ? x : s.x; };
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
  double y0 = std::numeric_limits<double>::infinity(), y1 = -y0;
  for (const PlotSeries& s : series) {
    for (double v : xs(s))
      if (std::isfinite(v)) x0 = std::min(x0, v), x1 = std::max(x1, v);
    for (double v : s.y)
      if (std::isfinite(v)) y0 = std::min(y0, v), y1 = std::max(y1, v);
  }
  if (!std::isfinite(x0)) x0 = 0.0, x1 = 1.0;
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
    const std::vector<double>& sx = xs(series[s]);
    const std::size_t n = std::min(sx.size(), series[s].y.size());
    for (std::size_t k = 1; k < n; ++k) {
      if (!std::isfinite(series[s].y[k - 1]) || !std::isfinite(series[s].y[k])) continue;
      const cv::Point a(px(sx[k - 1]), py(series[s].y[k - 1])), b(px(sx[k]), py(series[s].y[k]));
      if (!series[s].dashed) {
        cv::line(m, a, b, c, 1, cv::LINE_AA);
        continue;
      }
      const double length = std::hypot(b.x - a.x, b.y - a.y);
      for (double d = 0.0; d < length; d += 12.0) {  // 8 pixels on, 4 off
        const double e = std::min(length, d + 8.0);
        cv::line(m, a + (b - a) * (d / length), a + (b - a) * (e / length), c, 2, cv::LINE_AA);
      }
    }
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
