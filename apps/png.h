#pragma once

/// PNG encoding of 8-bit images with zlib alone. OpenCV's imgcodecs would do it, but it links
/// about 120 shared libraries (GDAL, GDCM, codecs) that every cleanarena command then loads at
/// start-up: ~0.25 s before main on a 2-core VM, during which a SIGTERM kills `serve` outright.

#include <cstdint>
#include <span>
#include <string>

namespace cleanarena::apps {

/// A PNG file of `height` rows of `width` pixels with `channels` interleaved 8-bit samples
/// (1: grey, 3: RGB, 4: RGBA), rows `stride` bytes apart. Throws std::invalid_argument for
/// sizes that do not fit `pixels`.
std::string EncodePng(std::span<const uint8_t> pixels, int width, int height, int channels, size_t stride);

}  // namespace cleanarena::apps
