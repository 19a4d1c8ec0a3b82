#include "cor/common/image_io.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>

#include "cor/common/error.hpp"

namespace cor::image_io {
namespace {
namespace fs = std::filesystem;

// Where the plugin is: $COR_IMAGE_IO_PLUGIN, else where the build put it, else beside the program.
std::vector<fs::path> plugin_candidates() {
  std::vector<fs::path> paths;
  if (const char* env = std::getenv("COR_IMAGE_IO_PLUGIN")) paths.emplace_back(env);
  paths.emplace_back(COR_IMAGE_IO_PLUGIN_PATH);
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) paths.push_back(self.parent_path() / fs::path(COR_IMAGE_IO_PLUGIN_PATH).filename());
  return paths;
}

const Plugin& load_plugin() {
  std::string tried;
  for (const fs::path& path : plugin_candidates()) {
    if (void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL)) {
      using Entry = const Plugin* (*)();
      if (auto entry = reinterpret_cast<Entry>(::dlsym(handle, "cor_image_io_plugin"))) return *entry();
      tried += "\n  " + path.string() + ": no cor_image_io_plugin symbol";
      continue;
    }
    tried += "\n  " + path.string() + ": " + ::dlerror();
  }
  throw Error("cannot load the image and video plugin (image files other than BMP, and videos, need it):" + tried);
}

// Loaded once per process, on first use (the dynamic linker's state is per process anyway).
const Plugin& plugin() {
  static const Plugin& loaded = load_plugin();
  return loaded;
}
}  // namespace

// A missing file is named as such, not reported later as an image that "cannot be decoded".
void require_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw Error(file.string() + ": no such file");
  if (fs::is_directory(file, ec)) throw Error(file.string() + ": is a directory, not an image file");
}

cv::Mat read(const fs::path& file, int flags) {
  require_file(file);
  return plugin().read(file.string(), flags);
}

size_t count_pages(const fs::path& file, int flags) {
  require_file(file);
  return plugin().count_pages(file.string(), flags);
}

bool read_pages(const fs::path& file, std::vector<cv::Mat>& pages, int start, int count, int flags) {
  return plugin().read_pages(file.string(), pages, start, count, flags);
}

bool write(const fs::path& file, const cv::Mat& image, const std::vector<int>& params) {
  return plugin().write(file.string(), image, params);
}

OpenedVideo open_video(const fs::path& file) { return plugin().open_video(file.string()); }

std::unique_ptr<VideoWriter> open_video_writer(const fs::path& file, const std::string& fourcc, double fps,
                                               cv::Size size, bool colour) {
  return plugin().open_video_writer(file.string(), fourcc, fps, size, colour);
}

}  // namespace cor::image_io
