#include "cor/common/files.hpp"

#include <fstream>
#include <random>
#include <sstream>

#include "cor/common/error.hpp"

namespace cor {
namespace fs = std::filesystem;

namespace {
fs::path temporary_beside(const fs::path& target) {
  std::random_device rd;
  auto tag = std::to_string(rd() % 1000000);
  return target.parent_path() / (".tmp." + target.stem().string() + "." + tag + target.extension().string());
}
}  // namespace

void write_atomic_with(const fs::path& target, const std::function<void(const fs::path&)>& write) {
  if (!target.parent_path().empty()) ensure_directory(target.parent_path());
  const fs::path tmp = temporary_beside(target);
  try {
    write(tmp);
    if (!fs::exists(tmp)) throw Error("nothing was written");
    fs::rename(tmp, target);
  } catch (const std::exception& e) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw Error("cannot write " + target.string() + ": " + e.what());
  }
}

void write_file_atomic(const fs::path& target, std::string_view content) {
  write_atomic_with(target, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error("cannot open for writing");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out) throw Error("write failed (disk full?)");
  });
}

std::string read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read " + path.string() + ": " + (fs::exists(path) ? "not readable" : "no such file"));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void ensure_directory(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw Error("cannot create directory " + dir.string() + ": " + ec.message());
}

}  // namespace cor
