#pragma once

/// Videos of recorded episodes (docs/recording.md#videos): `cleanarena video` and `tournament
/// --videos`. Each observation of a demo is a frame: the camera image where it was recorded
/// (physics with frames) with the grid drawn where perception put it (the record's pixel_cell)
/// and a picture-in-picture of the perceived cell states, else the cell states alone; on both
/// the acted cell, the tool's path so far, and a caption (step, action, reward, dirt fraction
/// where there is truth). Encoded through OpenCV's videoio on Debian's
/// FFmpeg libraries: H.264 (libx264) where the build offers it, else MPEG-4 part 2.

#include <string>

#include "record/recording.h"

namespace cleanarena::apps {

struct VideoResult {
  int frames = 0;
  int width = 0, height = 0;
  std::string codec;  // "h264" or "mp4v"
};

/// Writes `trace` as a video to `path` (.mp4) at `fps` (1..60), atomically (temporary name,
/// renamed). Throws std::runtime_error when no encoder opens.
VideoResult WriteEpisodeVideo(const record::Trace& trace, const std::string& path, int fps = 10);

struct VideoOptions {
  std::string file;  // a recording
  int episode = 0;   // demo index
  std::string out = "episode.mp4";
  int fps = 10;
};

/// `cleanarena video`: 0 written, 2 for a file, episode or flag that cannot be used.
int RunVideoCommand(const VideoOptions& opt);

}  // namespace cleanarena::apps
