// Tracking speed: frames/s of decoding alone and of the whole pipeline, on 1152x864 8-bit sequences as
// BMP, uncompressed TIFF, PNG and MRAW (issue 3's targets: pipeline >= 0.9 of decode-only; >= 4000
// frames/s for MRAW and BMP as a whole process; peak memory <= 200 MB for 4000 frames).
//   bench_track_speed [--frames N] [--dir DIR] [--cor PATH_TO_COR] [--formats bmp,tiff,png,mraw]
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <vector>

#include "cor/tracker/synth.hpp"
#include "cor/tracker/track.hpp"

using namespace cor::tracker;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A drop that stays in view: released just above the 72 mm field, bouncing with e = 0.9.
fs::path render_reference(const fs::path& root, int frames) {
  fs::path dir = root / "bmp";
  if (fs::exists(dir / "truth.json")) return dir;
  SynthPhysics p;
  p.drop_height_m = 0.075;
  p.cor = CorLaw::parse("0.9");
  SynthCamera c;
  c.frames = frames;
  c.format = "bmp";
  c.noise_sigma = 3;
  c.flicker = 0.02;
  c.start_s = 0.03;
  std::fprintf(stderr, "rendering %d frames of 1152x864...\n", frames);
  render_drop_test(p, c, dir);
  return dir;
}

void convert(const fs::path& bmp, const fs::path& dir, const std::string& ext, const std::vector<int>& params) {
  if (fs::exists(dir)) return;
  fs::create_directories(dir);
  for (const auto& e : fs::directory_iterator(bmp)) {
    if (e.path().extension() != ".bmp") continue;
    cv::Mat m = cv::imread(e.path().string(), cv::IMREAD_GRAYSCALE);
    cv::imwrite((dir / (e.path().stem().string() + ext)).string(), m, params);
  }
}

// An 8-bit Photron recording: a .cih text header and the frames back to back in a .mraw.
void write_mraw(const fs::path& bmp, const fs::path& dir, int frames) {
  if (fs::exists(dir)) return;
  fs::create_directories(dir);
  std::ofstream raw(dir / "drop.mraw", std::ios::binary);
  int width = 0, height = 0;
  for (int k = 0; k < frames; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.bmp", k);
    cv::Mat m = cv::imread((bmp / name).string(), cv::IMREAD_GRAYSCALE);
    width = m.cols, height = m.rows;
    raw.write(reinterpret_cast<const char*>(m.data), static_cast<std::streamsize>(m.total()));
  }
  std::ofstream(dir / "drop.cih") << "#Camera Information Header\nRecord Rate(fps) : 4000\nShutter Speed(s) : 1/10000\n"
                                  << "Total Frame : " << frames << "\nStart Frame : 0\nImage Width : " << width
                                  << "\nImage Height : " << height << "\nColor Type : Mono\nColor Bit : 8\n"
                                  << "EffectiveBit Depth : 8\nEffectiveBit Side : Lower\nFile Format : MRaw\n";
}

double decode_only(const FrameSource& source, int threads) {
  std::atomic<size_t> next{0};
  std::atomic<long> checksum{0};
  auto t0 = Clock::now();
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&] {
      for (size_t i = next++; i < source.size(); i = next++) checksum += source.read(i).at<uchar>(0, 0);
    });
  for (auto& t : pool) t.join();
  return source.size() / seconds_since(t0);
}

struct ProcessRun {
  double fps, peak_mb;
  int status;
};

// The whole program (startup, reference, tracking, outputs) as a user runs it.
ProcessRun whole_process(const std::string& cor, const fs::path& source, size_t frames, const fs::path& out) {
  auto t0 = Clock::now();
  pid_t pid = fork();
  if (pid == 0) {
    execl(cor.c_str(), cor.c_str(), "track", source.c_str(), "--fps", "4000", "--mm-per-px", "0.09", "--out",
          out.c_str(), "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  rusage usage{};
  wait4(pid, &status, 0, &usage);
  return {frames / seconds_since(t0), usage.ru_maxrss / 1024.0, WIFEXITED(status) ? WEXITSTATUS(status) : -1};
}
}  // namespace

int main(int argc, char** argv) {
  int frames = 2000;
  std::string formats = "bmp,tiff,png,mraw";
  fs::path root = fs::temp_directory_path() / "cor_track_speed";
  std::string cor = (fs::path(argv[0]).parent_path() / "../../apps/cor/cor").string();
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i];
    if (a == "--frames") frames = std::stoi(argv[i + 1]);
    if (a == "--dir") root = argv[i + 1];
    if (a == "--cor") cor = argv[i + 1];
    if (a == "--formats") formats = argv[i + 1];
  }
  root /= std::to_string(frames);
  fs::path bmp = render_reference(root, frames);
  convert(bmp, root / "tiff", ".tif", {cv::IMWRITE_TIFF_COMPRESSION, 1});
  convert(bmp, root / "png", ".png", {});
  write_mraw(bmp, root / "mraw", frames);
  const unsigned cores = std::thread::hardware_concurrency();
  std::printf("%d frames of 1152x864 8-bit, %u cores\n", frames, cores);
  std::printf("| format | decode-only, 1 thread | decode-only, %u threads | pipeline (library) | ratio | "
              "whole process | peak RSS |\n|---|---|---|---|---|---|---|\n", cores);
  for (const std::string format : {"bmp", "tiff", "png", "mraw"}) {
    if (("," + formats + ",").find("," + format + ",") == std::string::npos) continue;
    fs::path source_path = format == "mraw" ? root / "mraw" / "drop.cih" : root / format;
    auto source = open_source(source_path);
    double one = decode_only(*source, 1), all = decode_only(*source, static_cast<int>(cores));
    TrackOptions options;
    options.fps = 4000;
    options.mm_per_px = 0.09;
    options.threads = static_cast<int>(cores);
    auto t0 = Clock::now();
    TrackResult r = track(*source, options);
    double pipeline = source->size() / seconds_since(t0);
    ProcessRun run = whole_process(cor, source_path, source->size(), root / ("out_" + format));
    std::printf("| %s | %.0f fps | %.0f fps | %.0f fps | %.2f | %.0f fps (exit %d) | %.0f MB |\n", format.c_str(), one,
                all, pipeline, pipeline / all, run.fps, run.status, run.peak_mb);
    std::fflush(stdout);
    (void)r;
  }
  return 0;
}
