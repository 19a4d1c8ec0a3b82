#include "cor/common/png.hpp"

#include <zlib.h>

#include <array>
#include <cstdint>
#include <vector>

#include "cor/common/error.hpp"

namespace cor {
namespace {
void put_u32(std::string& out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<char>((v >> shift) & 0xFF));
}

// A chunk: length, type, data, and the CRC-32 of type and data.
void put_chunk(std::string& out, const char* type, const std::string& data) {
  put_u32(out, static_cast<uint32_t>(data.size()));
  const size_t type_at = out.size();
  out.append(type, 4);
  out += data;
  const auto* crc_from = reinterpret_cast<const Bytef*>(out.data() + type_at);
  put_u32(out, static_cast<uint32_t>(crc32(0L, crc_from, static_cast<uInt>(4 + data.size()))));
}

// PNG colour type and the image's pixels in PNG order (RGB, RGBA) one row after another.
std::pair<int, cv::Mat> png_pixels(const cv::Mat& image) {
  if (image.depth() != CV_8U) throw Error("internal: encode_png needs an 8-bit image");
  cv::Mat pixels(image.size(), image.type());
  switch (image.channels()) {
    case 1:
      image.copyTo(pixels);
      return {0, pixels};
    case 3:
      cv::mixChannels(image, pixels, std::vector<int>{0, 2, 1, 1, 2, 0});
      return {2, pixels};
    case 4:
      cv::mixChannels(image, pixels, std::vector<int>{0, 2, 1, 1, 2, 0, 3, 3});
      return {6, pixels};
  }
  throw Error("internal: encode_png needs 1, 3 or 4 channels");
}
}  // namespace

std::string encode_png(const cv::Mat& image) {
  const auto [colour_type, pixels] = png_pixels(image);
  const size_t row_bytes = static_cast<size_t>(pixels.cols) * pixels.elemSize();
  // Filter type 2 (Up): each byte minus the byte above it.
  std::vector<Bytef> filtered((row_bytes + 1) * static_cast<size_t>(pixels.rows));
  for (int y = 0; y < pixels.rows; ++y) {
    Bytef* out = filtered.data() + (row_bytes + 1) * static_cast<size_t>(y);
    const uchar* row = pixels.ptr<uchar>(y);
    const uchar* above = y > 0 ? pixels.ptr<uchar>(y - 1) : nullptr;
    out[0] = 2;
    for (size_t k = 0; k < row_bytes; ++k) out[k + 1] = static_cast<Bytef>(row[k] - (above ? above[k] : 0));
  }
  uLongf packed_size = compressBound(static_cast<uLong>(filtered.size()));
  std::string packed(packed_size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size, filtered.data(),
                static_cast<uLong>(filtered.size()), Z_DEFAULT_COMPRESSION) != Z_OK)
    throw Error("PNG encoder: zlib failed");
  packed.resize(packed_size);

  std::string header;
  put_u32(header, static_cast<uint32_t>(pixels.cols));
  put_u32(header, static_cast<uint32_t>(pixels.rows));
  header += std::string{8, static_cast<char>(colour_type), 0, 0, 0};  // depth, colour, deflate, filters, no interlace
  std::string png("\x89PNG\r\n\x1a\n", 8);
  put_chunk(png, "IHDR", header);
  put_chunk(png, "IDAT", packed);
  put_chunk(png, "IEND", "");
  return png;
}

}  // namespace cor
