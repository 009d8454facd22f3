#include "apps/png.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace cleanarena::apps {
namespace {

uint32_t Get32(const std::string& s, size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | static_cast<uint8_t>(s[at + static_cast<size_t>(i)]);
  return v;
}

// The file parses as PNG: signature, chunks with valid CRCs, IHDR as asked, and IDAT inflating
// to the rows (filter byte 0, then the pixels) exactly.
TEST(PngTest, EncodesRowsThatDecodeToThePixels) {
  const int w = 5, h = 3, channels = 3;
  const size_t stride = 16;  // rows padded, as cv::Mat may be
  std::vector<uint8_t> pixels(stride * h, 0xee);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w * channels; ++x) pixels[stride * y + x] = static_cast<uint8_t>(y * 40 + x);
  }
  const std::string png = EncodePng(pixels, w, h, channels, stride);
  ASSERT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  size_t at = 8;
  std::string idat, types;
  while (at < png.size()) {
    const uint32_t len = Get32(png, at);
    const std::string type = png.substr(at + 4, 4), data = png.substr(at + 8, len);
    const uint32_t crc = Get32(png, at + 8 + len);
    EXPECT_EQ(crc, crc32(crc32(0L, reinterpret_cast<const Bytef*>(type.data()), 4), reinterpret_cast<const Bytef*>(data.data()), len))
        << type;
    types += type + " ";
    if (type == "IHDR") {
      EXPECT_EQ(Get32(data, 0), 5u);
      EXPECT_EQ(Get32(data, 4), 3u);
      EXPECT_EQ(data[8], 8);  // bit depth
      EXPECT_EQ(data[9], 2);  // RGB
    }
    if (type == "IDAT") idat += data;
    at += 12 + len;
  }
  EXPECT_EQ(types, "IHDR IDAT IEND ");
  std::vector<uint8_t> raw((w * channels + 1) * h);
  uLongf size = raw.size();
  ASSERT_EQ(uncompress(raw.data(), &size, reinterpret_cast<const Bytef*>(idat.data()), idat.size()), Z_OK);
  ASSERT_EQ(size, raw.size());
  for (int y = 0; y < h; ++y) {
    EXPECT_EQ(raw[(w * channels + 1) * y], 0) << "filter type";
    for (int x = 0; x < w * channels; ++x) EXPECT_EQ(raw[(w * channels + 1) * y + 1 + x], pixels[stride * y + x]);
  }
}

TEST(PngTest, RefusesSizesThePixelsDoNotHold) {
  std::vector<uint8_t> pixels(10);
  EXPECT_THROW(EncodePng(pixels, 4, 1, 3, 12), std::invalid_argument);
  EXPECT_THROW(EncodePng(pixels, 0, 1, 3, 12), std::invalid_argument);
  EXPECT_THROW(EncodePng(pixels, 2, 1, 2, 4), std::invalid_argument);
  EXPECT_NO_THROW(EncodePng(pixels, 2, 1, 3, 6));
}

}  // namespace
}  // namespace cleanarena::apps
