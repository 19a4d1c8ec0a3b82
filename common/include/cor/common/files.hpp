#pragma once
// Files are written whole or not at all: content goes to a temporary name beside the target and is
// renamed over it only once complete.
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace cor {

void write_file_atomic(const std::filesystem::path& target, std::string_view content);

// For writers that need a file name (cv::imwrite, HDF5): `write` fills the temporary path it is given.
// The temporary keeps the target's extension so that format detection by extension still works.
void write_atomic_with(const std::filesystem::path& target,
                       const std::function<void(const std::filesystem::path& temporary)>& write);

std::string read_text_file(const std::filesystem::path& path);

void ensure_directory(const std::filesystem::path& dir);

}  // namespace cor
