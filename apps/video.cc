#include "apps/video.h"
#include "apps/process.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace cleanarena::apps {
namespace {

constexpr int kCellPx = 24;  // a cell's side in the cell-state picture

// The perceived state of every cell: its class distribution's mean colour (a class without a
// colour is grey), the cells as a rows × cols picture; the acted cell outlined, the tool's
// path so far drawn through the cells' centres.
cv::Mat CellPicture(const record::Trace& t, size_t obs, int acted) {
  cv::Mat img(t.rows * kCellPx, t.cols * kCellPx, CV_8UC3, cv::Scalar(40, 40, 40));
  const size_t k = static_cast<size_t>(t.k);
  for (int c = 0; c < t.n; ++c) {
    double rgb[3] = {0, 0, 0};
    for (size_t j = 0; j < k; ++j) {
      const double p = t.class_probs[(obs * static_cast<size_t>(t.n) + static_cast<size_t>(c)) * k + j];
      for (int ch = 0; ch < 3; ++ch) rgb[ch] += p * (t.class_colors.empty() ? 0.5 : t.class_colors[j * 3 + static_cast<size_t>(ch)]);
    }
    const int r = c / t.cols, col = c % t.cols;
    const cv::Rect cell(col * kCellPx, r * kCellPx, kCellPx - 1, kCellPx - 1);
    cv::rectangle(img, cell, cv::Scalar(255 * rgb[2], 255 * rgb[1], 255 * rgb[0]), cv::FILLED);  // BGR
    if (!t.observed[obs * static_cast<size_t>(t.n) + static_cast<size_t>(c)]) {
      cv::line(img, cell.tl(), cell.br(), cv::Scalar(90, 90, 90), 1);  // hidden in this observation
    }
  }
  auto centre = [&](int c) { return cv::Point((c % t.cols) * kCellPx + kCellPx / 2, (c / t.cols) * kCellPx + kCellPx / 2); };
  for (size_t i = 1; i <= obs; ++i) {
    cv::line(img, centre(t.tool_cell[i - 1]), centre(t.tool_cell[i]), cv::Scalar(255, 160, 40), 2, cv::LINE_AA);
  }
  if (acted >= 0 && acted < t.n) {
    cv::rectangle(img, cv::Rect((acted % t.cols) * kCellPx, (acted / t.cols) * kCellPx, kCellPx - 1, kCellPx - 1),
                  cv::Scalar(0, 230, 255), 2);
  }
  return img;
}

// The grid where perception put it (Trace::pixel_cell): cell borders, the acted cell tinted,
// the tool's path through the cells' pixel centroids.
void DrawGridOnFrame(const record::Trace& t, size_t obs, int acted, cv::Mat& view) {
  const int w = t.frame_w, h = t.frame_h;
  std::vector<double> sx(static_cast<size_t>(t.n), 0.0), sy(static_cast<size_t>(t.n), 0.0), count(static_cast<size_t>(t.n), 0.0);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int c = t.pixel_cell[static_cast<size_t>(y * w + x)];
      if (c < 0) continue;
      sx[static_cast<size_t>(c)] += x, sy[static_cast<size_t>(c)] += y, count[static_cast<size_t>(c)] += 1;
      cv::Vec3b& p = view.at<cv::Vec3b>(y, x);
      const bool border = (x + 1 < w && t.pixel_cell[static_cast<size_t>(y * w + x + 1)] != c) ||
                          (y + 1 < h && t.pixel_cell[static_cast<size_t>((y + 1) * w + x)] != c);
      if (border) {
        p = cv::Vec3b(static_cast<uint8_t>((p[0] + 255) / 2), static_cast<uint8_t>((p[1] + 255) / 2), static_cast<uint8_t>((p[2] + 255) / 2));
      } else if (c == acted) {
        p = cv::Vec3b(static_cast<uint8_t>(p[0] * 0.6), static_cast<uint8_t>(p[1] * 0.6 + 0.4 * 230), static_cast<uint8_t>(p[2] * 0.6 + 0.4 * 255));
      }
    }
  }
  auto centroid = [&](int c) {
    const size_t i = static_cast<size_t>(c);
    return count[i] > 0 ? cv::Point(static_cast<int>(sx[i] / count[i]), static_cast<int>(sy[i] / count[i])) : cv::Point(-1, -1);
  };
  for (size_t i = 1; i <= obs; ++i) {
    const cv::Point a = centroid(t.tool_cell[i - 1]), b = centroid(t.tool_cell[i]);
    if (a.x >= 0 && b.x >= 0) cv::line(view, a, b, cv::Scalar(255, 160, 40), 2, cv::LINE_AA);
  }
}

std::string Caption(const record::Trace& t, size_t obs) {
  char buf[160];
  const int n = t.n;
  if (obs == 0) {
    std::snprintf(buf, sizeof buf, "reset, seed %llu", static_cast<unsigned long long>(t.seed));
  } else {
    const int a = t.actions[obs - 1];
    std::snprintf(buf, sizeof buf, "step %zu/%zu  %s  reward %+.3f", obs, t.steps(),
                  a >= n ? "STOP" : ("clean " + std::to_string(a)).c_str(), t.rewards[obs - 1]);
  }
  std::string s = buf;
  if (t.has_truth && obs < t.dirt_fraction.size()) {
    std::snprintf(buf, sizeof buf, "  dirt %.1f %%", 100.0 * t.dirt_fraction[obs]);
    s += buf;
  }
  return s;
}

void Text(cv::Mat& img, const std::string& s, cv::Point at) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

}  // namespace

VideoResult WriteEpisodeVideo(const record::Trace& t, const std::string& path, int fps) {
  if (fps < 1 || fps > 60) throw std::invalid_argument("fps = " + std::to_string(fps) + ": must be in [1, 60]");
  const size_t frames = t.steps() + 1;
  const bool camera = !t.rgb.empty() && t.frame_w > 0 && t.frame_h > 0;
  // the frame size: the camera's, or the cell picture with room for the caption; even (H.264)
  const cv::Mat probe = CellPicture(t, 0, -1);
  // (at least 480 wide without a camera: the caption's room)
  int w = camera ? t.frame_w : std::max(probe.cols + 20, 480), h = camera ? t.frame_h : probe.rows + 50;
  w += w % 2, h += h % 2;
  static std::atomic<uint64_t> counter{0};
  const std::string temp = path + ".tmp." + std::to_string(getpid()) + "." + std::to_string(counter++) + ".mp4";
  VideoResult out;
  cv::VideoWriter writer;
  for (const auto& [fourcc, name] : {std::pair{cv::VideoWriter::fourcc('a', 'v', 'c', '1'), "h264"},
                                     std::pair{cv::VideoWriter::fourcc('m', 'p', '4', 'v'), "mp4v"}}) {
    if (writer.open(temp, cv::CAP_FFMPEG, fourcc, fps, cv::Size(w, h))) {
      out.codec = name;
      break;
    }
  }
  if (!writer.isOpened()) throw std::runtime_error("video: no H.264 or MPEG-4 encoder opens for " + path);
  const size_t px = static_cast<size_t>(t.frame_w) * static_cast<size_t>(t.frame_h) * 3;
  for (size_t i = 0; i < frames; ++i) {
    const int acted = i > 0 ? t.acted_cell[i - 1] : -1;
    cv::Mat cells = CellPicture(t, i, acted);
    cv::Mat frame(h, w, CV_8UC3, cv::Scalar(20, 20, 20));
    if (camera) {
      cv::Mat rgb(t.frame_h, t.frame_w, CV_8UC3, const_cast<uint8_t*>(&t.rgb[i * px]));
      cv::Mat view = frame(cv::Rect(0, 0, t.frame_w, t.frame_h));
      cv::cvtColor(rgb, view, cv::COLOR_RGB2BGR);
      if (!t.pixel_cell.empty()) DrawGridOnFrame(t, i, acted, view);
      // the picture-in-picture: the cell states in the top right corner, a quarter of the width
      const int pw = std::max(2, w / 4), ph = std::max(2, cells.rows * pw / cells.cols);
      cv::Mat small;
      cv::resize(cells, small, cv::Size(pw, std::min(ph, h - 30)), 0, 0, cv::INTER_AREA);
      small.copyTo(frame(cv::Rect(w - small.cols - 8, 8, small.cols, small.rows)));
    } else {
      cells.copyTo(frame(cv::Rect((w - cells.cols) / 2, 10, cells.cols, cells.rows)));
    }
    Text(frame, Caption(t, i), cv::Point(10, h - 14));
    writer.write(frame);
    ++out.frames;
  }
  writer.release();
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) {
    std::filesystem::remove(temp, ec);
    throw std::runtime_error("video: cannot rename " + temp + " to " + path);
  }
  out.width = w;
  out.height = h;
  return out;
}

int RunVideoCommand(const VideoOptions& opt) {
  // read whole first in a child with limits (RunReplayCommand's reason)
  if (const std::string why = ReadRecordingIsolated(opt.file); !why.empty()) {
    std::fprintf(stderr, "video: %s: reading it %s\n", opt.file.c_str(), why.c_str());
    return 2;
  }
  try {
    const record::Recording rec = record::OpenRecording(opt.file);
    if (opt.episode < 0 || static_cast<size_t>(opt.episode) >= rec.demos.size()) {
      std::fprintf(stderr, "video: --episode = %d: %s holds %zu episodes\n", opt.episode, opt.file.c_str(), rec.demos.size());
      return 2;
    }
    const record::Trace t = record::ReadDemo(opt.file, rec.demos[static_cast<size_t>(opt.episode)]);
    const VideoResult v = WriteEpisodeVideo(t, opt.out, opt.fps);
    std::printf("video: %s (%d frames, %dx%d, %s, %d fps%s)\n", opt.out.c_str(), v.frames, v.width, v.height, v.codec.c_str(),
                opt.fps, t.rgb.empty() ? "; no camera frames in the record: the cell states alone" : "");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "video: %s\n", e.what());
    return 2;
  }
}

}  // namespace cleanarena::apps
