#include "apps/png.h"

#include <zlib.h>

#include <stdexcept>
#include <vector>

namespace cleanarena::apps {
namespace {

void Put32(std::string& out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out += static_cast<char>((v >> shift) & 0xff);
}

// length, type, data, CRC over type and data (PNG spec §5.3)
void Chunk(std::string& out, const char type[4], const std::string& data) {
  Put32(out, static_cast<uint32_t>(data.size()));
  const size_t at = out.size();
  out.append(type, 4);
  out += data;
  const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(out.data() + at), static_cast<uInt>(out.size() - at));
  Put32(out, static_cast<uint32_t>(crc));
}

}  // namespace

std::string EncodePng(std::span<const uint8_t> pixels, int width, int height, int channels, size_t stride) {
  if (width < 1 || height < 1 || width > (1 << 16) || height > (1 << 16)) {
    throw std::invalid_argument("EncodePng: size " + std::to_string(width) + "x" + std::to_string(height) + " outside 1..65536");
  }
  if (channels != 1 && channels != 3 && channels != 4) throw std::invalid_argument("EncodePng: channels must be 1, 3 or 4");
  const size_t row = static_cast<size_t>(width) * static_cast<size_t>(channels);
  if (stride < row || pixels.size() < stride * static_cast<size_t>(height - 1) + row) {
    throw std::invalid_argument("EncodePng: the pixels do not hold " + std::to_string(height) + " rows of " + std::to_string(row) + " bytes");
  }
  // each row: filter type 0 (none), then its bytes
  std::vector<uint8_t> raw;
  raw.reserve((row + 1) * static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) {
    raw.push_back(0);
    const uint8_t* r = pixels.data() + stride * static_cast<size_t>(y);
    raw.insert(raw.end(), r, r + row);
  }
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::string idat(size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(idat.data()), &size, raw.data(), static_cast<uLong>(raw.size()), 6) != Z_OK) {
    throw std::runtime_error("EncodePng: zlib failed");
  }
  idat.resize(size);
  std::string ihdr;
  Put32(ihdr, static_cast<uint32_t>(width));
  Put32(ihdr, static_cast<uint32_t>(height));
  ihdr += static_cast<char>(8);                                            // bit depth
  ihdr += static_cast<char>(channels == 1 ? 0 : channels == 3 ? 2 : 6);    // grey, RGB, RGBA
  ihdr += std::string(3, '\0');                                            // deflate, adaptive filters, no interlace
  std::string out("\x89PNG\r\n\x1a\n", 8);
  Chunk(out, "IHDR", ihdr);
  Chunk(out, "IDAT", idat);
  Chunk(out, "IEND", "");
  return out;
}

}  // namespace cleanarena::apps
