#include "cor/tracker/bmp_reader.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include "cor/common/error.hpp"

namespace cor::tracker {

namespace {
uint32_t u32(const unsigned char* p) { return p[0] | (p[1] << 8) | (p[2] << 16) | (static_cast<uint32_t>(p[3]) << 24); }
uint16_t u16(const unsigned char* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }

class File {
 public:
  explicit File(const std::filesystem::path& path) : fd_(::open(path.c_str(), O_RDONLY)) {}
  ~File() {
    if (fd_ >= 0) ::close(fd_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  bool ok() const { return fd_ >= 0; }
  // Reads up to n bytes at offset; returns how many were read.
  size_t read_at(void* buffer, size_t n, off_t offset) const {
    size_t done = 0;
    while (done < n) {
      ssize_t got = ::pread(fd_, static_cast<char*>(buffer) + done, n - done, offset + static_cast<off_t>(done));
      if (got <= 0) break;
      done += static_cast<size_t>(got);
    }
    return done;
  }

 private:
  int fd_;
};

bool grey_palette(const unsigned char* palette, int entries) {
  for (int i = 0; i < entries; ++i)
    if (palette[4 * i] != i || palette[4 * i + 1] != i || palette[4 * i + 2] != i) return false;
  return true;
}
}  // namespace

std::optional<cv::Mat> read_grey_bmp(const std::filesystem::path& path) {
  File file(path);
  if (!file.ok()) return std::nullopt;
  unsigned char header[54 + 1024];
  const size_t got = file.read_at(header, sizeof header, 0);
  if (got < 54 || header[0] != 'B' || header[1] != 'M') return std::nullopt;
  const uint32_t pixel_offset = u32(header + 10), info_size = u32(header + 14);
  const int32_t width = static_cast<int32_t>(u32(header + 18)), height = static_cast<int32_t>(u32(header + 22));
  const uint16_t bits = u16(header + 28);
  const uint32_t compression = u32(header + 30);
  uint32_t colours = u32(header + 46);
  if (colours == 0) colours = 256;
  if (info_size < 40 || bits != 8 || compression != 0 || width <= 0 || height == 0 || colours > 256) return std::nullopt;
  const size_t palette_at = 14 + info_size;
  if (palette_at + 4 * colours > got || !grey_palette(header + palette_at, static_cast<int>(colours))) return std::nullopt;

  const int rows = height > 0 ? height : -height;
  const size_t stride = (static_cast<size_t>(width) + 3) & ~size_t(3);
  // Read the padded rows straight into the frame's buffer, then drop the padding and put the rows top
  // down (a positive height stores them bottom-up) in place: no second buffer.
  cv::Mat frame(rows, static_cast<int>(stride), CV_8U);
  if (file.read_at(frame.data, stride * rows, pixel_offset) != stride * rows)
    throw Error(path.string() + ": truncated BMP (" + std::to_string(rows) + " rows of " + std::to_string(width) +
                " pixels expected)");
  if (height > 0) {
    std::vector<unsigned char> row(stride);
    for (int r = 0; r < rows / 2; ++r) {
      std::memcpy(row.data(), frame.ptr(r), stride);
      std::memcpy(frame.ptr(r), frame.ptr(rows - 1 - r), stride);
      std::memcpy(frame.ptr(rows - 1 - r), row.data(), stride);
    }
  }
  if (stride != static_cast<size_t>(width)) frame = frame.colRange(0, width).clone();
  return frame;
}

}  // namespace cor::tracker
