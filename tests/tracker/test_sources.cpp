// Camera files and video: Photron .cih/.cihx + .mraw (8, 12-bit packed, 16-bit Lower/Higher), video files
// through VideoCapture, multi-page TIFF stacks, open_source's dispatch, and the real 30,000 fps clip.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <thread>

#include "cor/common/csv.hpp"
#include "cor/common/error.hpp"
#include "camera_sources.hpp"
#include "cor/tracker/track.hpp"
#include "shared_data.hpp"
#include "temp_path.hpp"

namespace fs = std::filesystem;
using namespace cor::tracker;

namespace {

fs::path fresh_dir(const std::string& name) { return cor::test::fresh_dir("src_" + name); }

void write_bytes(const fs::path& p, const std::vector<unsigned char>& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// A synthetic recording: pixel (f, y, x) has a value that differs between neighbours and frames.
struct Recording {
  int width = 6, height = 4, frames = 3;
  int storage_bits = 8, effective_bits = 8;
  bool higher = false;
  long start_frame = 100;
  double fps = 4000;

  int value(int f, int y, int x) const { return (f * 1013 + y * 97 + x * 13 + 5) % (1 << effective_bits); }
  // What the camera stores: Higher puts the value in the top bits, with junk in the bits below.
  int stored(int f, int y, int x) const {
    const int v = value(f, y, x);
    return higher ? (v << (storage_bits - effective_bits)) | ((x + y) & ((1 << (storage_bits - effective_bits)) - 1)) : v;
  }

  std::vector<unsigned char> frame_bytes(int f) const {
    std::vector<int> pixels;
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) pixels.push_back(stored(f, y, x));
    std::vector<unsigned char> out;
    for (size_t k = 0; k < pixels.size(); ++k) {
      const int p = pixels[k];
      if (storage_bits == 8) {
        out.push_back(static_cast<unsigned char>(p));
      } else if (storage_bits == 16) {
        out.push_back(static_cast<unsigned char>(p & 0xFF));  // little-endian
        out.push_back(static_cast<unsigned char>(p >> 8));
      } else if (k % 2 == 0) {  // 12-bit packed MSB-first, pixel pairs in three bytes
        const int q = pixels[k + 1];
        out.push_back(static_cast<unsigned char>(p >> 4));
        out.push_back(static_cast<unsigned char>(((p & 0xF) << 4) | (q >> 8)));
        out.push_back(static_cast<unsigned char>(q & 0xFF));
      }
    }
    return out;
  }

  std::vector<unsigned char> data(int frame_count) const {
    std::vector<unsigned char> all;
    for (int f = 0; f < frame_count; ++f) {
      auto b = frame_bytes(f);
      all.insert(all.end(), b.begin(), b.end());
    }
    return all;
  }

  std::string cih(const std::string& extra = "") const {
    std::ostringstream s;
    s << "#Camera Information Header\r\nDate : 2024/1/1\r\nCamera Type : Synthetic\r\nRecord Rate(fps) : " << fps
      << "\r\nShutter Speed(s) : 1/10000\r\nTotal Frame : " << frames << "\r\nStart Frame : " << start_frame
      << "\r\nImage Width : " << width << "\r\nImage Height : " << height
      << "\r\nColor Type : Mono\r\nColor Bit : " << storage_bits << "\r\nFile Format : MRaw\r\nEffectiveBit Depth : "
      << effective_bits << "\r\nEffectiveBit Side : " << (higher ? "Higher" : "Lower") << "\r\nPartition Number: 1\r\n"
      << extra << "\r\n#Photron Fastcam Viewer Version Information:\r\nSaved Time : 13:17\r\nEND\r\n";
    return s.str();
  }

  // As the camera software writes it: a binary preamble, then the XML (with a decoy recordRate and
  // resolution in deviceInfo that the reader must not take).
  std::vector<unsigned char> cihx() const {
    std::ostringstream s;
    s << "<?xml version=\"1.0\" encoding=\"utf-8\"?>\r\n<cih>\r\n<deviceInfo><deviceName>Synthetic X</deviceName>"
      << "<recordRate>1</recordRate><resolution><width>1</width><height>1</height></resolution></deviceInfo>\r\n"
      << "<imageFileInfo><fileFormat>Mraw</fileFormat></imageFileInfo>\r\n<imageDataInfo><resolution><width>"
      << width << "</width><height>" << height << "</height></resolution><colorInfo><type>Raw</type><bit>"
      << storage_bits << "</bit></colorInfo><effectiveBit><depth>" << effective_bits << "</depth><side>"
      << (higher ? "Higher" : "Lower") << "</side></effectiveBit></imageDataInfo>\r\n<frameInfo><totalFrame>" << frames
      << "</totalFrame><startFrame>" << start_frame << "</startFrame><skipFrame>1</skipFrame></frameInfo>\r\n"
      << "<recordInfo><recordRate>" << fps << "</recordRate><shutterSpeed>50000</shutterSpeed>"
      << "<shutterSpeedNsec>20000</shutterSpeedNsec></recordInfo>\r\n</cih>\r\n";
    std::vector<unsigned char> bytes(0x100, 0);
    const std::string magic = "!!! This file can not be edited. !!!";
    std::copy(magic.begin(), magic.end(), bytes.begin());
    const std::string xml = s.str();
    bytes.insert(bytes.end(), {'C', 'I', 'H', 'X', 1, 0, 0, 0});
    bytes.insert(bytes.end(), xml.begin(), xml.end());
    bytes.insert(bytes.end(), {2, 0, 0x78, 1, 0, 0, 0x3c, 0x33, 0x1a});  // trailing binary block
    return bytes;
  }

  // Writes NAME.cih (or .cihx) and NAME.mraw with `data_frames` frames of data; returns the header.
  fs::path write(const fs::path& dir, const std::string& name, bool xml = false, int data_frames = -1) const {
    fs::path header = dir / (name + (xml ? ".cihx" : ".cih"));
    if (xml)
      write_bytes(header, cihx());
    else
      std::ofstream(header, std::ios::binary) << cih();
    write_bytes(dir / (name + ".mraw"), data(data_frames < 0 ? frames : data_frames));
    return header;
  }
};

Recording twelve_bit(int width, int height, int frames) {
  Recording rec;
  rec.storage_bits = rec.effective_bits = 12;
  rec.width = width;
  rec.height = height;
  rec.frames = frames;
  return rec;
}

void expect_exact(const FrameSource& src, const Recording& rec) {
  ASSERT_EQ(src.size(), static_cast<size_t>(rec.frames));
  for (int f = rec.frames - 1; f >= 0; --f) {  // backwards: random access, not a stream
    cv::Mat m = src.read(static_cast<size_t>(f));
    ASSERT_EQ(m.rows, rec.height);
    ASSERT_EQ(m.cols, rec.width);
    ASSERT_EQ(m.depth(), rec.storage_bits == 8 ? CV_8U : CV_16U);
    for (int y = 0; y < rec.height; ++y)
      for (int x = 0; x < rec.width; ++x) {
        const int got = m.depth() == CV_8U ? m.at<uint8_t>(y, x) : m.at<uint16_t>(y, x);
        ASSERT_EQ(got, rec.value(f, y, x)) << "frame " << f << " pixel (" << x << "," << y << ")";
      }
    EXPECT_EQ(src.frame_number(static_cast<size_t>(f)), rec.start_frame + f);
  }
  // Bands of rows, as a search window reads them, into one buffer kept from frame to frame.
  cv::Mat buffer;
  const std::vector<cv::Range> bands = {cv::Range(1, std::min(rec.height, 4)), cv::Range(rec.height - 1, rec.height)};
  for (int f = 0; f < rec.frames; ++f) {
    EXPECT_EQ(src.read_rows(static_cast<size_t>(f), bands, buffer), !src.reads_part_of_frames());
    for (const cv::Range& band : bands)
      for (int y = band.start; y < band.end; ++y)
        for (int x = 0; x < rec.width; ++x) {
          const int got = buffer.depth() == CV_8U ? buffer.at<uint8_t>(y, x) : buffer.at<uint16_t>(y, x);
          ASSERT_EQ(got, rec.value(f, y, x)) << "rows of frame " << f << " pixel (" << x << "," << y << ")";
        }
  }
  EXPECT_DOUBLE_EQ(src.full_scale(), (1 << rec.effective_bits) - 1.0);
  ASSERT_TRUE(src.fps());
  EXPECT_DOUBLE_EQ(*src.fps(), rec.fps);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const cor::Error& e) {
    return e.what();
  }
  return "(no error)";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

}  // namespace

TEST(Mraw, EightBitFromCih) {
  auto dir = fresh_dir("mraw8");
  Recording rec;
  auto header = rec.write(dir, "clip");
  MrawSource src(header);
  expect_exact(src, rec);
  expect_exact(MrawSource(header, MrawAccess::memory_map), rec);
  ASSERT_TRUE(src.header().shutter_s);
  EXPECT_DOUBLE_EQ(*src.header().shutter_s, 1e-4);
  EXPECT_EQ(src.header().camera, "Synthetic");
  // open_source finds the recording from its header or from its data file.
  expect_exact(*open_source(header), rec);
  expect_exact(*open_source(dir / "clip.mraw"), rec);
}

TEST(Mraw, TwelveBitPackedFromCihx) {
  auto dir = fresh_dir("mraw12");
  Recording rec = twelve_bit(10, 4, 4);
  rec.fps = 30000;
  auto header = rec.write(dir, "clip", /*xml=*/true);
  auto src = open_source(header);
  expect_exact(*src, rec);
  expect_exact(MrawSource(header, MrawAccess::memory_map), rec);
  auto& mraw = dynamic_cast<MrawSource&>(*src);
  EXPECT_EQ(mraw.header().camera, "Synthetic X");
  ASSERT_TRUE(mraw.header().shutter_s);
  EXPECT_DOUBLE_EQ(*mraw.header().shutter_s, 20000e-9);  // the nanosecond field wins over 1/50000
}

TEST(Mraw, SixteenBitLowerAndHigher) {
  auto dir = fresh_dir("mraw16");
  for (bool higher : {false, true}) {
    Recording rec;
    rec.storage_bits = 16;
    rec.effective_bits = 12;
    rec.higher = higher;
    rec.frames = 5;
    auto header = rec.write(dir, higher ? "high" : "low", /*xml=*/higher);
    SCOPED_TRACE(higher ? "Higher" : "Lower");
    expect_exact(MrawSource(header), rec);
    expect_exact(MrawSource(header, MrawAccess::memory_map), rec);
  }
  Recording full;
  full.storage_bits = full.effective_bits = 16;
  expect_exact(MrawSource(full.write(dir, "full")), full);
}

// Frames larger than the 48 KiB read buffer: pixels on both sides of a chunk boundary land in place.
TEST(Mraw, FramesLargerThanOneReadChunk) {
  auto dir = fresh_dir("mraw_large");
  Recording packed = twelve_bit(256, 201, 2);  // 77184 bytes a frame
  expect_exact(MrawSource(packed.write(dir, "p12")), packed);
  Recording high;
  high.storage_bits = 16;
  high.effective_bits = 10;
  high.higher = true;
  high.width = 200;
  high.height = 151;  // 60400 bytes a frame
  high.frames = 2;
  expect_exact(MrawSource(high.write(dir, "h16")), high);
}

// An odd width puts every other row's first pixel in the middle of a 3-byte pair of 12-bit pixels: a
// band read must start at the pair (the reference is the recording's own pixel values).
TEST(Mraw, TwelveBitOddWidthReadsRowBands) {
  const fs::path dir = cor::test::fresh_dir("mraw_odd");
  const Recording rec = twelve_bit(7, 6, 3);
  expect_exact(MrawSource(rec.write(dir, "odd")), rec);
  expect_exact(MrawSource(rec.write(dir, "odd_map"), MrawAccess::memory_map), rec);
}

TEST(Mraw, TruncatedOrMismatchedDataIsRefused) {
  auto dir = fresh_dir("mraw_bad");
  const Recording rec = twelve_bit(6, 4, 3);
  auto header = rec.write(dir, "short", false, 2);
  std::string e = error_of([&] { MrawSource src(header); });
  EXPECT_TRUE(contains(e, "short.mraw")) << e;
  EXPECT_TRUE(contains(e, "truncated")) << e;
  EXPECT_TRUE(contains(e, "108 bytes")) << e;  // 3 frames x 6x4 x 1.5 bytes expected
  EXPECT_TRUE(contains(e, "72 bytes")) << e;   // what is there

  header = rec.write(dir, "long", false, 5);
  e = error_of([&] { MrawSource src(header); });
  EXPECT_TRUE(contains(e, "does not match its header")) << e;
  EXPECT_TRUE(contains(e, "180 bytes")) << e;

  std::ofstream(dir / "half.cih", std::ios::binary) << rec.cih();
  auto bytes = rec.data(3);
  bytes.resize(bytes.size() - 1);  // not a whole number of frames
  write_bytes(dir / "half.mraw", bytes);
  EXPECT_TRUE(contains(error_of([&] { open_source(dir / "half.mraw"); }), "truncated"));
}

TEST(Mraw, HeaderErrorsNameTheFileAndField) {
  auto dir = fresh_dir("mraw_hdr");
  Recording rec;
  rec.write(dir, "ok");
  auto write_cih = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / (name + ".cih"), std::ios::binary) << text;
    write_bytes(dir / (name + ".mraw"), rec.data(rec.frames));
    return dir / (name + ".cih");
  };
  auto replace = [](std::string text, const std::string& from, const std::string& to) {
    return text.replace(text.find(from), from.size(), to);
  };
  const std::string good = rec.cih();
  std::string e = error_of([&] { MrawSource(write_cih("bits", replace(good, "Color Bit : 8", "Color Bit : 10"))); });
  EXPECT_TRUE(contains(e, "bits.cih") && contains(e, "unsupported bit depth 10")) << e;
  e = error_of([&] { MrawSource(write_cih("colour", replace(good, "Color Type : Mono", "Color Type : Color"))); });
  EXPECT_TRUE(contains(e, "colour")) << e;
  e = error_of([&] { MrawSource(write_cih("norate", replace(good, "Record Rate(fps)", "Rate"))); });
  EXPECT_TRUE(contains(e, "norate.cih") && contains(e, "Record Rate(fps)")) << e;
  e = error_of([&] { MrawSource(write_cih("nan", replace(good, "Total Frame : 3", "Total Frame : three"))); });
  EXPECT_TRUE(contains(e, "Total Frame") && contains(e, "not an integer")) << e;
  e = error_of([&] { MrawSource(write_cih("side", replace(good, "Side : Lower", "Side : Middle"))); });
  EXPECT_TRUE(contains(e, "Middle")) << e;

  write_bytes(dir / "lonely.mraw", rec.data(1));
  e = error_of([&] { open_source(dir / "lonely.mraw"); });
  EXPECT_TRUE(contains(e, "lonely.mraw") && contains(e, "no camera header")) << e;
  fs::remove(dir / "ok.mraw");
  e = error_of([&] { open_source(dir / "ok.cih"); });
  EXPECT_TRUE(contains(e, "ok.mraw") && contains(e, "does not exist")) << e;
  write_bytes(dir / "junk.cihx", {1, 2, 3, 4});
  EXPECT_TRUE(contains(error_of([&] { open_source(dir / "junk.cihx"); }), "no <cih>"));
  EXPECT_TRUE(contains(error_of([&] { open_source(dir / "nothing_here.cih"); }), "nothing_here.cih"));
}

TEST(Mraw, ConcurrentReadsAgree) {
  auto dir = fresh_dir("mraw_mt");
  const Recording rec = twelve_bit(64, 32, 40);
  const fs::path header = rec.write(dir, "mt");
  for (MrawAccess access : {MrawAccess::positional_read, MrawAccess::memory_map}) {
    MrawSource src(header, access);
    std::vector<int> bad(2, 0);
    auto work = [&](int t) {
      for (int round = 0; round < 5; ++round)
        for (int f = t; f < rec.frames; f += 2) {
          cv::Mat m = src.read(static_cast<size_t>(f));
          bad[t] += m.at<uint16_t>(31, 63) != rec.value(f, 31, 63) || m.at<uint16_t>(0, 0) != rec.value(f, 0, 0);
        }
    };
    std::thread a(work, 0), b(work, 1);
    a.join();
    b.join();
    EXPECT_EQ(bad[0] + bad[1], 0);
  }
}

namespace {
// Frame i of the test videos: grey 40 with a 12x12 square of 220 at x = 4 i.
cv::Mat video_frame(int i) {
  cv::Mat m(48, 96, CV_8UC3, cv::Scalar::all(40));
  cv::rectangle(m, cv::Rect(4 * i, 18, 12, 12), cv::Scalar::all(220), cv::FILLED);
  return m;
}

bool write_video(const fs::path& file, const char* fourcc, int frames) {
  cv::VideoWriter writer(file.string(), cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]), 25.0,
                         cv::Size(96, 48), true);
  if (!writer.isOpened()) return false;
  writer.set(cv::VIDEOWRITER_PROP_QUALITY, 100);
  for (int i = 0; i < frames; ++i) writer.write(video_frame(i));
  return true;
}

// The square's column found again: lossy codecs change grey levels by a few units, never its place.
void expect_square_at(const cv::Mat& m, int i) {
  ASSERT_EQ(m.type(), CV_8UC1);
  ASSERT_EQ(m.size(), cv::Size(96, 48));
  const cv::Rect square(4 * i, 18, 12, 12);
  EXPECT_NEAR(cv::mean(m(square))[0], 220, 6) << "frame " << i;
  EXPECT_NEAR(m.at<uint8_t>(5, (4 * i + 50) % 96), 40, 6) << "frame " << i;
  EXPECT_NEAR(cv::mean(m(cv::Rect(4 * i + 2, 20, 8, 8)))[0], 220, 3) << "frame " << i;
}

void expect_video_round_trip(const fs::path& file, int frames) {
  auto src = open_source(file);
  ASSERT_NE(dynamic_cast<VideoSource*>(src.get()), nullptr);
  ASSERT_EQ(src->size(), static_cast<size_t>(frames));
  ASSERT_TRUE(src->fps());
  EXPECT_NEAR(*src->fps(), 25.0, 1e-6);
  EXPECT_DOUBLE_EQ(src->full_scale(), 255.0);
  for (int i : {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19}) expect_square_at(src->read(i), i);
  for (int i : {17, 3, 2, 19, 0, 10, 11, 5}) expect_square_at(src->read(i), i);  // jumps back and forth
  EXPECT_EQ(src->frame_number(7), 7);
}
}  // namespace

TEST(Video, MjpegAviRoundTrip) {
  auto dir = fresh_dir("video");
  ASSERT_TRUE(write_video(dir / "drop.avi", "MJPG", 20)) << "this OpenCV cannot write MJPG AVI";
  expect_video_round_trip(dir / "drop.avi", 20);
}

TEST(Video, InterFrameMp4SeeksExactly) {
  auto dir = fresh_dir("video_mp4");
  if (!write_video(dir / "drop.mp4", "mp4v", 20)) GTEST_SKIP() << "no MPEG-4 writer in this OpenCV";
  expect_video_round_trip(dir / "drop.mp4", 20);
}

TEST(Video, ConcurrentReadersGetTheirFrames) {
  auto dir = fresh_dir("video_mt");
  ASSERT_TRUE(write_video(dir / "drop.avi", "MJPG", 20));
  VideoSource src(dir / "drop.avi");
  std::vector<int> bad(2, 0);
  auto work = [&](int t) {
    for (int f = t; f < 20; f += 2) {
      cv::Mat m = src.read(static_cast<size_t>(f));
      bad[t] += std::abs(cv::mean(m(cv::Rect(4 * f + 2, 20, 8, 8)))[0] - 220) > 3;
    }
  };
  std::thread a(work, 0), b(work, 1);
  a.join();
  b.join();
  EXPECT_EQ(bad[0] + bad[1], 0);
}

TEST(Video, UnreadableFileIsAClearError) {
  auto dir = fresh_dir("video_bad");
  std::ofstream(dir / "notes.avi") << "this is not a video";
  std::string e = error_of([&] { open_source(dir / "notes.avi"); });
  EXPECT_TRUE(contains(e, "notes.avi") && contains(e, "cannot open as a video")) << e;
  e = error_of([&] { open_source(dir / "missing.mp4"); });
  EXPECT_TRUE(contains(e, "missing.mp4") && contains(e, "no such file")) << e;
}

namespace {
// A video read by VideoSource (preloaded, as the tracker reads it) gives OpenCV's VideoCapture's frames
// byte for byte, its frame rate and count, and the same rows through read_rows as through read().
void expect_opencv_frames(const fs::path& file, size_t rows_every = 1) {
  SCOPED_TRACE(file.string());
  VideoSource src(file);
#ifdef COR_EXPECT_LIBAV
  EXPECT_EQ(src.backend(), "FFmpeg (libavcodec, read directly)");
#endif
  cv::VideoCapture capture(file.string(), cv::CAP_FFMPEG);
  ASSERT_TRUE(capture.isOpened());
  EXPECT_EQ(src.size(), static_cast<size_t>(std::llround(capture.get(cv::CAP_PROP_FRAME_COUNT))));
  ASSERT_TRUE(src.fps());
  EXPECT_EQ(*src.fps(), capture.get(cv::CAP_PROP_FPS));  // exactly: t = frame / fps
  src.preload({});
  ASSERT_TRUE(src.random_access());
  cv::Mat expected, rows;
  size_t i = 0;
  for (; capture.read(expected); ++i) {
    ASSERT_LT(i, src.size());
    const cv::Mat native = src.read_native(i);
    ASSERT_EQ(native.size(), expected.size());
    ASSERT_EQ(native.type(), expected.type());
    ASSERT_EQ(cv::norm(native, expected, cv::NORM_INF), 0) << "frame " << i;
    if (i % rows_every) continue;
    // Two bands at odd rows (the conversion works on row pairs) give the rows of the whole frame.
    const int h = native.rows;
    const cv::Range bands[] = {cv::Range(h / 5 | 1, h / 3 | 1), cv::Range(h - 7, h)};
    EXPECT_FALSE(src.read_rows(i, bands, rows));
    const cv::Mat whole = src.read(i);
    for (const cv::Range& b : bands)
      EXPECT_EQ(cv::norm(rows.rowRange(b), whole.rowRange(b), cv::NORM_INF), 0) << "frame " << i;
  }
  EXPECT_EQ(i, src.size());
}
}  // namespace

namespace {
// A streamed video (as a recording too long to be kept whole is read: decoded in order as read, into a
// few reused buffers) gives OpenCV's frames too: read in order, by rows, and after jumps back (a jump
// back decodes again from the start), with the frames read before the first jump back kept.
void expect_streamed_opencv_frames(const fs::path& file, size_t rows_every = 1) {
  SCOPED_TRACE(file.string());
  std::vector<cv::Mat> expected;
  cv::VideoCapture capture(file.string(), cv::CAP_FFMPEG);
  ASSERT_TRUE(capture.isOpened());
  for (cv::Mat m; capture.read(m);) expected.push_back(m.clone());
  VideoSource src(file, 0);
  src.preload({});
#ifdef COR_EXPECT_LIBAV
  EXPECT_EQ(src.backend(), "FFmpeg (libavcodec, read directly)");
  EXPECT_TRUE(src.streamed());
#endif
  if (!src.streamed()) GTEST_SKIP() << "FFmpeg is not read directly here: nothing streamed";
  EXPECT_FALSE(src.random_access());
  EXPECT_TRUE(src.reads_part_of_frames());
  ASSERT_EQ(src.size(), expected.size());
  const size_t n = expected.size();
  // Samples spread over the recording first (kept), then every frame in order, then jumps back and forth.
  std::vector<size_t> order{0, n / 3, n / 2, n - 1, n / 3};
  for (size_t i = 0; i < n; ++i) order.push_back(i);
  for (size_t i : {n - 2, size_t{1}, n / 2, size_t{0}, n - 1}) order.push_back(i);
  cv::Mat rows;
  for (size_t k = 0; k < order.size(); ++k) {
    const size_t i = order[k];
    ASSERT_EQ(cv::norm(src.read_native(i), expected[i], cv::NORM_INF), 0) << "frame " << i << " (read " << k << ")";
    if (i % rows_every) continue;
    const int h = expected[i].rows;
    const cv::Range bands[] = {cv::Range(h / 5 | 1, h / 3 | 1), cv::Range(h - 7, h)};
    EXPECT_FALSE(src.read_rows(i, bands, rows));
    const cv::Mat whole = src.read(i);
    for (const cv::Range& b : bands)
      EXPECT_EQ(cv::norm(rows.rowRange(b), whole.rowRange(b), cv::NORM_INF), 0) << "frame " << i;
  }
}
}  // namespace

TEST(Video, StreamedGivesOpenCVsFramesMjpeg) {
  auto dir = fresh_dir("video_stream_mjpg");
  ASSERT_TRUE(write_video(dir / "drop.avi", "MJPG", 20));
  expect_streamed_opencv_frames(dir / "drop.avi");
}

TEST(Video, StreamedGivesOpenCVsFramesMpeg4) {
  auto dir = fresh_dir("video_stream_mp4");
  if (!write_video(dir / "drop.mp4", "mp4v", 20)) GTEST_SKIP() << "no MPEG-4 writer in this OpenCV";
  expect_streamed_opencv_frames(dir / "drop.mp4");
}

// The phone recording streamed: the tracking gives the same detections and bounces as with the video
// kept whole (the same frames, the same reference, the same runs).
TEST(Video, StreamedRealH264GivesTheSameTrack) {
  const fs::path video = cor::test::shared_file("data/real/RedBall.mp4");
  COR_REQUIRE_SHARED_FILE(video);
  VideoSource whole(video), streamed(video, 0);
  const TrackResult a = track(static_cast<FrameSource&>(whole), TrackOptions{});
  const TrackResult b = track(static_cast<FrameSource&>(streamed), TrackOptions{});
  ASSERT_EQ(a.detections.size(), b.detections.size());
  for (size_t i = 0; i < a.detections.size(); ++i) {
    EXPECT_EQ(a.detections[i].found, b.detections[i].found) << "frame " << i;
    EXPECT_EQ(a.detections[i].x_px, b.detections[i].x_px) << "frame " << i;
    EXPECT_EQ(a.detections[i].y_px, b.detections[i].y_px) << "frame " << i;
  }
  ASSERT_EQ(a.bounces.size(), b.bounces.size());
  for (size_t k = 0; k < a.bounces.size(); ++k) {
    EXPECT_EQ(a.bounces[k].measured, b.bounces[k].measured) << "bounce " << k + 1;
    if (a.bounces[k].measured) {
      EXPECT_EQ(a.bounces[k].cor, b.bounces[k].cor) << "bounce " << k + 1;
    }
  }
}

TEST(Video, DirectDecodeGivesOpenCVsFramesMjpeg) {
  auto dir = fresh_dir("video_same_mjpg");
  ASSERT_TRUE(write_video(dir / "drop.avi", "MJPG", 20));
  expect_opencv_frames(dir / "drop.avi");
}

TEST(Video, DirectDecodeGivesOpenCVsFramesMpeg4) {
  auto dir = fresh_dir("video_same_mp4");
  if (!write_video(dir / "drop.mp4", "mp4v", 20)) GTEST_SKIP() << "no MPEG-4 writer in this OpenCV";
  expect_opencv_frames(dir / "drop.mp4");
}

TEST(Video, DirectDecodeGivesOpenCVsFramesFfv1) {
  auto dir = fresh_dir("video_same_ffv1");
  if (!write_video(dir / "drop.avi", "FFV1", 20)) GTEST_SKIP() << "no FFV1 writer in this OpenCV";
  expect_opencv_frames(dir / "drop.avi");
}

// The real phone recording (H.264 High, 4:2:0, 1080x1920 shown from a 1088-wide coded frame).
TEST(Video, DirectDecodeGivesOpenCVsFramesRealH264) {
  const fs::path video = cor::test::shared_file("data/real/RedBall.mp4");
  COR_REQUIRE_SHARED_FILE(video);
  expect_opencv_frames(video, 16);
}

// A truncated recording: an MP4 whose index (moov) was at the end cannot be opened at all; one whose
// index comes first (the phone's) gives its first frames, and each frame after the cut is a clear
// error naming the file and the frame, which the tracker reports as skipped.
TEST(Video, TruncatedMp4IsAClearError) {
  auto dir = fresh_dir("video_truncated");
  if (write_video(dir / "whole.mp4", "mp4v", 20)) {
    const auto size = fs::file_size(dir / "whole.mp4");
    fs::copy_file(dir / "whole.mp4", dir / "cut.mp4");
    fs::resize_file(dir / "cut.mp4", size / 2);
    const std::string e = error_of([&] { open_source(dir / "cut.mp4"); });
    EXPECT_TRUE(contains(e, "cut.mp4") && contains(e, "cannot open as a video")) << e;
  }
  const fs::path video = cor::test::shared_file("data/real/RedBall.mp4");
  COR_REQUIRE_SHARED_FILE(video);
  fs::copy_file(video, dir / "phone_cut.mp4");
  fs::permissions(dir / "phone_cut.mp4", fs::perms::owner_write, fs::perm_options::add);
  fs::resize_file(dir / "phone_cut.mp4", fs::file_size(video) / 2);
  auto src = open_source(dir / "phone_cut.mp4");
  ASSERT_EQ(src->size(), 65u);  // what the index says
  src->preload({});
  EXPECT_EQ(src->read(0).size(), cv::Size(1080, 1920));
  const std::string e = error_of([&] { src->read(64); });
  EXPECT_TRUE(contains(e, "phone_cut.mp4 frame 64") && contains(e, "cannot be decoded")) << e;
  // Streamed, the same: the first frames, then a clear error for each frame after the cut (known after
  // the first, not decoded again).
  VideoSource streamed(dir / "phone_cut.mp4", 0);
  streamed.preload({});
  EXPECT_EQ(streamed.read(0).size(), cv::Size(1080, 1920));
  for (size_t i : {64, 63, 64}) {
    const std::string s = error_of([&] { streamed.read(i); });
    EXPECT_TRUE(contains(s, "phone_cut.mp4 frame " + std::to_string(i)) && contains(s, "cannot be decoded")) << s;
  }
  EXPECT_EQ(streamed.read(1).size(), cv::Size(1080, 1920));  // back to the start: still readable
}

TEST(TiffStack, PagesRoundTripAcrossChunks) {
  auto dir = fresh_dir("tiff");
  // 70 pages: more than one decoded chunk (64 pages at most), read forwards, backwards and across.
  std::vector<cv::Mat> pages;
  for (int i = 0; i < 70; ++i) {
    cv::Mat m(30, 40, CV_16U);
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) m.at<uint16_t>(y, x) = static_cast<uint16_t>(i * 900 + y * 40 + x);
    pages.push_back(m);
  }
  ASSERT_TRUE(cv::imwritemulti((dir / "stack.tif").string(), pages));
  auto src = open_source(dir / "stack.tif");
  ASSERT_NE(dynamic_cast<TiffStackSource*>(src.get()), nullptr);
  ASSERT_EQ(src->size(), 70u);
  EXPECT_DOUBLE_EQ(src->full_scale(), 65535.0);
  EXPECT_FALSE(src->fps());
  for (int i : {0, 1, 63, 64, 69, 65, 2, 40}) {
    cv::Mat m = src->read(static_cast<size_t>(i));
    ASSERT_EQ(m.type(), CV_16UC1);
    EXPECT_EQ(cv::norm(m, pages[i], cv::NORM_INF), 0.0) << "page " << i;
  }
  EXPECT_EQ(src->frame_number(12), 12);
  EXPECT_TRUE(contains(error_of([&] { src->read(70); }), "page 70"));
}

TEST(TiffStack, EightBitColourPagesBecomeGrey) {
  auto dir = fresh_dir("tiff8");
  std::vector<cv::Mat> pages = {cv::Mat(5, 7, CV_8UC3, cv::Scalar(10, 10, 10)), cv::Mat(5, 7, CV_8UC3, cv::Scalar(200, 200, 200))};
  ASSERT_TRUE(cv::imwritemulti((dir / "rgb.tiff").string(), pages));
  TiffStackSource src(dir / "rgb.tiff");
  ASSERT_EQ(src.size(), 2u);
  EXPECT_DOUBLE_EQ(src.full_scale(), 255.0);
  EXPECT_EQ(src.read(1).type(), CV_8UC1);
  EXPECT_EQ(src.read(1).at<uint8_t>(4, 6), 200);
  std::ofstream(dir / "broken.tif") << "II*\0garbage";
  EXPECT_TRUE(contains(error_of([&] { open_source(dir / "broken.tif"); }), "broken.tif"));
}

TEST(OpenSource, FolderStillOpensAsFrames) {
  auto dir = fresh_dir("folder");
  cv::imwrite((dir / "f1.png").string(), cv::Mat(4, 4, CV_8U, cv::Scalar(9)));
  auto src = open_source(dir);
  ASSERT_NE(dynamic_cast<FolderSource*>(src.get()), nullptr);
  EXPECT_EQ(src->read(0).at<uint8_t>(0, 0), 9);
  EXPECT_TRUE(contains(error_of([&] { open_source(dir / "nope"); }), "nope: no such file or directory"));
}

namespace {
const fs::path kRealClip = fs::path(COR_SOURCE_DIR) / ".." / "shared" / "data" / "real" / "ball_12bit.cihx";
}

TEST(RealClip, ReadsAllFifteenFramesAtThirtyThousandFps) {
  COR_REQUIRE_SHARED_FILE(kRealClip);
  auto src = open_source(kRealClip);
  auto& mraw = dynamic_cast<MrawSource&>(*src);
  ASSERT_EQ(src->size(), 15u);
  ASSERT_TRUE(src->fps());
  EXPECT_DOUBLE_EQ(*src->fps(), 30000.0);
  ASSERT_TRUE(mraw.header().shutter_s);
  EXPECT_DOUBLE_EQ(*mraw.header().shutter_s, 1.0 / 50000);
  EXPECT_EQ(mraw.header().storage_bits, 12);
  EXPECT_DOUBLE_EQ(src->full_scale(), 4095.0);
  EXPECT_EQ(src->frame_number(0), 52);  // startFrame
  EXPECT_EQ(src->frame_number(14), 66);  // playbackEndFrameNo
  // The first two pixels, unpacked here by hand from the file's first three bytes.
  std::ifstream raw(fs::path(kRealClip).replace_extension(".mraw"), std::ios::binary);
  unsigned char b[3];
  raw.read(reinterpret_cast<char*>(b), 3);
  for (size_t i = 0; i < src->size(); ++i) {
    cv::Mat m = src->read(i);
    ASSERT_EQ(m.size(), cv::Size(384, 384));
    ASSERT_EQ(m.type(), CV_16UC1);
    double lo, hi;
    cv::minMaxLoc(m, &lo, &hi);
    EXPECT_LE(hi, 4095.0);
    EXPECT_GT(hi - lo, 500.0) << "frame " << i << " has no contrast: misread bits?";
    if (i == 0) {
      EXPECT_EQ(m.at<uint16_t>(0, 0), (b[0] << 4) | (b[1] >> 4));
      EXPECT_EQ(m.at<uint16_t>(0, 1), ((b[1] & 0xF) << 8) | b[2]);
    }
  }
}

namespace {
// A blank reference for the clip, which has none: the ball is in every frame and moves 37 px in all, less
// than its 126 px diameter, so a per-pixel median over the frames still shows most of it. Each row of
// frame 0 is replaced by its median: the ball covers under half of any row, and the plate's horizontal
// edge, which the detector masks below, is kept.
fs::path write_row_median_reference(const FrameSource& src, const fs::path& file) {
  cv::Mat first = src.read(0), ref(first.size(), CV_16U);
  for (int y = 0; y < first.rows; ++y) {
    std::vector<uint16_t> row(first.ptr<uint16_t>(y), first.ptr<uint16_t>(y) + first.cols);
    std::nth_element(row.begin(), row.begin() + row.size() / 2, row.end());
    ref.row(y).setTo(row[row.size() / 2] * 16);  // 12-bit values to the 16-bit scale of a PNG reference
  }
  EXPECT_TRUE(cv::imwrite(file.string(), ref));
  return file;
}

struct TrackRun {
  int status = 0;
  std::string log;
  size_t rows = 0, tracked = 0;
  double residual_rms_px = 0;
};

TrackRun run_cor_track(const fs::path& source, const fs::path& out, const std::string& options) {
  TrackRun run;
  const std::string command = std::string("\"") + COR_EXE + "\" track \"" + source.string() + "\" --out \"" +
                              out.string() + "\" --quiet " + options + " > \"" + (out / "log.txt").string() + "\" 2>&1";
  run.status = std::system(command.c_str());
  std::ifstream in(out / "log.txt");
  std::stringstream text;
  text << in.rdbuf();
  run.log = text.str();
  if (!fs::exists(out / "trajectory.csv")) return run;
  auto table = cor::read_csv(out / "trajectory.csv");
  const size_t residual = table.column("residual_px"), found = table.column("found");
  double sum2 = 0;
  for (size_t row = 0; row < table.size(); ++row) {
    if (table.field(row, found) != "1") continue;
    const double r = table.number(row, residual);
    if (std::isnan(r)) continue;
    sum2 += r * r;
    ++run.tracked;
  }
  run.rows = table.size();
  if (run.tracked) run.residual_rms_px = std::sqrt(sum2 / static_cast<double>(run.tracked));
  return run;
}
}  // namespace

// The ball falls through the 15 frames without reaching the plate: no COR (exit status 1, "never
// bounces"), but the trajectory and summary are written, and the centre follows one parabola.
TEST(RealClip, CorTrackFollowsTheBallWithSubPixelScatter) {
  COR_REQUIRE_SHARED_FILE(kRealClip);
  const fs::path out = fresh_dir("real_track");
  auto src = open_source(kRealClip);
  const fs::path ref = write_row_median_reference(*src, out / "reference.png");
  TrackRun run = run_cor_track(kRealClip, out, "--background \"" + ref.string() + "\"");
  ASSERT_TRUE(fs::exists(out / "summary.json")) << run.log;
  EXPECT_TRUE(contains(run.log, "15 frames at 30000 fps")) << run.log;
  EXPECT_TRUE(contains(run.log, "never bounces")) << run.log;
  EXPECT_EQ(run.rows, 15u) << run.log;
  EXPECT_EQ(run.tracked, 15u) << run.log;
  std::cout << "real clip: " << run.tracked << " frames tracked, ballistic fit residual RMS " << run.residual_rms_px
            << " px\n";
  // Measured 0.0033 px; 0.02 leaves room for detector changes while staying far below 0.1 px.
  EXPECT_LT(run.residual_rms_px, 0.02) << run.log;
}

// What the issue asks of plain `cor track` on the clip. A per-pixel median of the 15 frames would still
// contain the ball (it moves 37 px, less than its diameter): 9.4 px RMS from fragments. The automatic
// reference now detects that case and uses a row-median reference (track.cpp), as the test above does.
TEST(RealClip, CorTrackWithTheAutomaticReference) {
  COR_REQUIRE_SHARED_FILE(kRealClip);
  const fs::path out = fresh_dir("real_track_auto");
  TrackRun run = run_cor_track(kRealClip, out, "");
  EXPECT_EQ(run.tracked, 15u) << run.log;
  EXPECT_LT(run.residual_rms_px, 0.02) << run.log;
}
