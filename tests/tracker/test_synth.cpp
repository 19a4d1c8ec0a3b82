// The synthetic drop test's physics against closed forms: free fall v = sqrt(2 g h), rebound e v,
// apex (e v)^2 / 2g, drag slows the fall; and the COR laws.
#include <gtest/gtest.h>

#include <cmath>

#include "cor/common/error.hpp"
#include "cor/tracker/synth.hpp"

using namespace cor::tracker;

TEST(Synth, FreeFallAndBouncesMatchClosedForms) {
  SynthPhysics p;
  p.drop_height_m = 0.2;
  p.cor = CorLaw::parse("0.8");
  DropTrajectory traj(p, 1.0);
  ASSERT_GE(traj.bounces().size(), 2u);
  const double v = std::sqrt(2 * 9.81 * 0.2);
  EXPECT_NEAR(traj.bounces()[0].v_impact_mps, v, 1e-9);
  EXPECT_NEAR(traj.bounces()[0].t_s, std::sqrt(2 * 0.2 / 9.81), 1e-9);
  EXPECT_NEAR(traj.bounces()[0].v_rebound_mps, 0.8 * v, 1e-9);
  EXPECT_NEAR(traj.bounces()[1].v_impact_mps, 0.8 * v, 1e-9);  // no drag: returns with the same speed
  double apex_t = traj.bounces()[0].t_s + 0.8 * v / 9.81;
  EXPECT_NEAR(traj.state_at(apex_t)[1] - p.diameter_m / 2, std::pow(0.8 * v, 2) / (2 * 9.81), 1e-9);
  EXPECT_NEAR(traj.state_at(apex_t)[3], 0.0, 1e-9);
}

TEST(Synth, AirDragSlowsTheFall) {
  SynthPhysics p;
  p.drop_height_m = 1.5;
  p.air_drag = true;
  DropTrajectory traj(p, 1.0);
  ASSERT_FALSE(traj.bounces().empty());
  double vacuum = std::sqrt(2 * 9.81 * 1.5);
  double v = traj.bounces()[0].v_impact_mps;
  EXPECT_LT(v, vacuum);
  // A 4 mm glass bead's terminal speed is ~ 16 m/s, so 1.5 m costs a few percent.
  EXPECT_GT(v, 0.95 * vacuum);
}

TEST(Synth, CorLaws) {
  EXPECT_DOUBLE_EQ(CorLaw::parse("0.7")(3.0), 0.7);
  auto logistic = CorLaw::parse("logistic:1,0.5,2,2");
  EXPECT_DOUBLE_EQ(logistic(2.0), 0.75);  // at v = C3 the logistic is half way
  auto points = CorLaw::parse("points:1:0.9,3:0.7");
  EXPECT_DOUBLE_EQ(points(2.0), 0.8);
  EXPECT_DOUBLE_EQ(points(0.5), 0.9);
  EXPECT_THROW(CorLaw::parse("1.2"), cor::UsageError);
  EXPECT_THROW(CorLaw::parse("logistic:1,2"), cor::UsageError);
}

// ---------------------------------------------------------------------------------------------------
// The rendered scene's effects, each checked in the pixels against its truth (issue 12, point 7).

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>  // the property codes only

#include "cor/common/files.hpp"
#include "cor/common/image_io.hpp"
#include "temp_path.hpp"

namespace {
namespace fs = std::filesystem;

// A small back-lit scene: 4 mm bead at 0.1 mm/px (radius 20 px), no blur, little noise.
SynthCamera small_camera() {
  SynthCamera c;
  c.width = 256;
  c.height = 400;
  c.mm_per_px = 0.1;
  c.plate_rows = 40;
  c.exposure_s = 0;
  c.noise_sigma = 1;
  c.format = "bmp";  // fast to write
  return c;
}

SynthPhysics small_drop(double height_m = 0.02, const std::string& cor = "0.7") {
  SynthPhysics p;
  p.drop_height_m = height_m;
  p.cor = CorLaw::parse(cor);
  return p;
}

struct Render {
  fs::path dir;
  SynthTruth truth;
  nlohmann::json json;
  std::string ext = ".png";
  cv::Mat frame(long k, int flags = cv::IMREAD_UNCHANGED) const {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05ld", k);
    const std::string file = name + ext;
    cv::Mat m = cv::imread((dir / file).string(), flags);
    EXPECT_FALSE(m.empty()) << file;
    return m;
  }
  ~Render() { fs::remove_all(dir); }
};

std::unique_ptr<Render> render(const SynthPhysics& p, const SynthCamera& c, const std::string& name) {
  auto r = std::make_unique<Render>();
  r->dir = cor::test::temp_path("synth_" + name);
  fs::remove_all(r->dir);
  r->ext = c.format == "bmp" ? ".bmp" : ".png";
  r->truth = render_drop_test(p, c, r->dir);
  r->json = nlohmann::json::parse(cor::read_text_file(r->dir / "truth.json"));
  return r;
}

// Centre (pixel centres at i + 0.5) and count of the pixels of an 8-bit grey image below (dark) or above
// (bright) a threshold, inside a window.
struct Blob {
  cv::Point2d centre;
  double area = 0;
};
Blob threshold_blob(const cv::Mat& grey, double threshold, bool dark, cv::Rect window = {}) {
  if (window.area() == 0) window = {0, 0, grey.cols, grey.rows};
  window &= cv::Rect(0, 0, grey.cols, grey.rows);
  double sx = 0, sy = 0, n = 0;
  for (int y = window.y; y < window.y + window.height; ++y)
    for (int x = window.x; x < window.x + window.width; ++x) {
      const double v = grey.at<uchar>(y, x);
      if (dark ? v < threshold : v > threshold) sx += x + 0.5, sy += y + 0.5, n += 1;
    }
  return {n > 0 ? cv::Point2d(sx / n, sy / n) : cv::Point2d(-1, -1), n};
}

double mean_around(const cv::Mat& grey, double x, double y, int half = 2) {
  cv::Rect box(static_cast<int>(x) - half, static_cast<int>(y) - half, 2 * half + 1, 2 * half + 1);
  return cv::mean(grey(box & cv::Rect(0, 0, grey.cols, grey.rows)))[0];
}

cv::Rect around(double x, double y, double half) {
  return {static_cast<int>(x - half), static_cast<int>(y - half), static_cast<int>(2 * half), static_cast<int>(2 * half)};
}

// FNV-1a over the pixel bytes of frames 0..n-1.
uint64_t pixel_hash(const Render& r, int n) {
  uint64_t h = 1469598103934665603ull;
  for (int k = 0; k < n; ++k) {
    cv::Mat m = r.frame(k);
    for (int y = 0; y < m.rows; ++y) {
      const uchar* row = m.ptr<uchar>(y);
      for (size_t i = 0; i < m.cols * m.elemSize(); ++i) h = (h ^ row[i]) * 1099511628211ull;
    }
  }
  return h;
}
}  // namespace

// No new option: the frames are the pixels the renderer made before the scene's effects existed. The
// hashes were taken from the previous renderer (commit a2743d3's `cor synth`, the BMP pixels hashed by a
// separate script) on the same settings.
TEST(SynthScene, DefaultRendersUnchanged) {
  SynthCamera c = small_camera();
  c.width = 96, c.height = 160, c.exposure_s = 1e-4, c.noise_sigma = 3, c.frames = 12, c.vignetting = 0.1;
  c.flicker = 0.02, c.format = "bmp";
  auto back = render(small_drop(0.005), c, "unchanged_back");
  EXPECT_EQ(pixel_hash(*back, 12), 9444688847463754367ull);
  c.front_lit = true;
  auto front = render(small_drop(0.005), c, "unchanged_front");
  EXPECT_EQ(pixel_hash(*front, 12), 11975874171286612169ull);
}

// The releaser holds the particle at rest in frames 0..N-1 where the truth says, touching its top, and
// retracts upward after the release while the particle falls.
TEST(SynthScene, ReleaserHoldsThenRetracts) {
  SynthCamera c = small_camera();
  c.scene.hold_frames = 8;
  c.frames = 30;
  auto r = render(small_drop(0.02), c, "releaser");
  const auto& t = r->truth;
  EXPECT_EQ(t.release_frame, 8);
  EXPECT_NEAR(t.release_t_s, 8 / c.fps, 1e-12);
  EXPECT_EQ(r->json["release_frame"].get<long>(), 8);
  // Held: at the release point (height 20 mm + radius above the plate), in every held frame.
  const double x0 = c.width / 2.0, y0 = (c.height - c.plate_rows) - (20.0 + 2.0) / c.mm_per_px;
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ(t.frames[k].state, "held");
    EXPECT_NEAR(t.frames[k].x_px, x0, 1e-9);
    EXPECT_NEAR(t.frames[k].y_px, y0, 1e-9);
    // The particle (level 25) is apart from the releaser (120) and the background (210) by its level.
    Blob b = threshold_blob(r->frame(k), (25 + 120) / 2.0, true, around(x0, y0, 30));
    EXPECT_NEAR(b.centre.x, x0, 0.15) << k;
    EXPECT_NEAR(b.centre.y, y0, 0.15) << k;
    EXPECT_NEAR(b.area, M_PI * 20 * 20, 0.03 * M_PI * 400) << k;
  }
  EXPECT_EQ(t.frames[8].state, "flight");
  EXPECT_GT(t.frames[29].y_px, y0 + 1);  // it falls after the release
  // The chuck's lower face touches the particle's top while held ...
  EXPECT_NEAR(t.frames[0].releaser_bottom_y_px, y0 - 20, 1e-9);
  cv::Mat held = r->frame(0);
  EXPECT_NEAR(mean_around(held, x0 - 25, y0 - 24, 1), 120, 4);  // the chuck's body beside the top
  EXPECT_NEAR(mean_around(held, x0 - 18, y0 - 16, 1), 120, 4);  // a jaw beside the upper half
  EXPECT_NEAR(mean_around(held, x0 - 40, y0 + 10, 1), 210, 4);  // background below the chuck's corner
  // ... and after the release it rises with the acceleration the truth gives: 0.5 a t^2.
  const int k = 29;
  const double t_after = (k - 8) / c.fps;
  const double lift_px = 0.5 * c.scene.releaser_accel_mps2 * t_after * t_after * 1000 / c.mm_per_px;
  EXPECT_NEAR(t.frames[k].releaser_bottom_y_px, y0 - 20 - lift_px, 1e-6);
  cv::Mat later = r->frame(k);
  const double bottom = t.frames[k].releaser_bottom_y_px;
  EXPECT_NEAR(mean_around(later, x0 + 25, bottom - 3, 1), 120, 4);
  EXPECT_NEAR(mean_around(later, x0 + 25, bottom + 2, 0), 210, 6);  // below the face (beside the jaws)
  EXPECT_EQ(r->json["frames"][0]["state"], "held");
}

// Shadows: darker than the background by the set fraction where the truth puts them; the one on the
// plate is darkest at contact.
TEST(SynthScene, ShadowsWhereTruthSays) {
  SynthCamera c = small_camera();
  c.scene.shadow = 0.3;
  c.scene.plate_tilt_deg = 4;
  c.scene.plate_depth_mm = 100;
  c.fps = 1000;
  c.frames = 120;
  auto r = render(small_drop(0.02), c, "shadow");
  const auto& t = r->truth;
  ASSERT_FALSE(t.bounces.empty());
  // In flight, on the background: the shadow's core is background * (1 - 0.3) (the background is 210).
  const TruthFrame& f = t.frames[2];
  ASSERT_LT(f.shadow_y_px + 20, t.plate_far_edge_y_px);
  EXPECT_NEAR(mean_around(r->frame(2), f.shadow_x_px, f.shadow_y_px), 210 * 0.7, 2);
  EXPECT_NEAR(mean_around(r->frame(2), f.shadow_x_px + 40, f.shadow_y_px), 210, 2);  // outside it
  // At contact, on the plate's top surface (level 130), beside the contact point.
  long kc = -1;
  for (const auto& fr : t.frames)
    if (fr.state == "contact") {
      kc = fr.frame;
      break;
    }
  ASSERT_GE(kc, 0);
  const TruthFrame& fc = t.frames[kc];
  ASSERT_GT(fc.plate_shadow_y_px, t.plate_far_edge_y_px + 3);
  const double px = fc.plate_shadow_x_px - 16, py = fc.plate_shadow_y_px;
  const double at_contact = mean_around(r->frame(kc), px, py, 1);
  // With the particle high its plate shadow lies farther right (0.3 px per px of height) and larger.
  const double before = mean_around(r->frame(0), px, py, 1);
  EXPECT_NEAR(before, 130, 4);
  EXPECT_LT(at_contact, 0.85 * before);
}

// The plate seen from above: a surface band whose far edge is above the contact rows; the particle coming
// toward the camera contacts on a different row at each bounce, where the truth says; a faint reflection.
TEST(SynthScene, TiltedPlateContactRowsAndReflection) {
  SynthCamera c = small_camera();
  c.scene.plate_tilt_deg = 3;
  c.scene.plate_depth_mm = 120;
  c.scene.depth_speed_mps = 0.1;
  c.scene.reflection = 0.15;
  c.fps = 1000;
  c.frames = 280;
  auto r = render(small_drop(0.02, "0.8"), c, "tilt");
  const auto& t = r->truth;
  ASSERT_GE(t.bounces.size(), 3u);
  const double sin_t = std::sin(3 * M_PI / 180), cos_t = std::cos(3 * M_PI / 180);
  const double plate_top = c.height - c.plate_rows;
  EXPECT_NEAR(t.plate_far_edge_y_px, plate_top - std::round(1200 * sin_t), 1e-9);
  for (size_t i = 0; i < t.bounces.size(); ++i) {
    const auto& b = t.bounces[i];
    // Depth from the middle of the plate, toward the camera at 0.1 m/s since the release.
    EXPECT_NEAR(b.depth_m, 0.06 - 0.1 * (b.t_s - t.release_t_s), 1e-9);
    EXPECT_NEAR(b.contact_y_px, plate_top - (0.002 * cos_t + b.depth_m * sin_t) * 1e4, 1e-6);
    EXPECT_LT(t.plate_far_edge_y_px, b.contact_y_px + 20);  // the far edge is above the contact row
    if (i > 0) {
      EXPECT_GT(b.contact_y_px - t.bounces[i - 1].contact_y_px, 1.0);  // nearer: lower in the image
    }
  }
  // The bands: background, top surface, front face.
  cv::Mat f0 = r->frame(0);
  EXPECT_NEAR(mean_around(f0, 10, t.plate_far_edge_y_px - 4, 1), 210, 3);
  EXPECT_NEAR(mean_around(f0, 10, t.plate_far_edge_y_px + 3, 1), 130, 4);
  EXPECT_NEAR(mean_around(f0, 10, plate_top + 10, 1), 50, 6);
  // At each contact the particle's centroid is on the truth's contact row (no blur: exposure 0).
  int mirrors = 0;
  for (const auto& fr : t.frames) {
    if (fr.state != "contact") continue;
    cv::Mat img = r->frame(fr.frame);
    Blob b = threshold_blob(img, (25 + 100) / 2.0, true, around(fr.x_px, fr.y_px, 24));
    EXPECT_NEAR(b.centre.x, fr.x_px, 0.15);
    EXPECT_NEAR(b.centre.y, fr.y_px, 0.15);
    // The reflection: the mirror image's centre (height -z) where it lies on the top surface, 15% of the way
    // from the surface to the particle's level (compared with the same pixel in frame 0, no reflection).
    const double up_c = (plate_top - fr.y_px) / 1e4, up_mirror = 2 * fr.depth_m * sin_t - up_c;
    const double mirror_y = plate_top - up_mirror * 1e4;
    if (mirror_y > plate_top - 3 || mirror_y < t.plate_far_edge_y_px + 3) continue;
    ++mirrors;
    EXPECT_NEAR(mean_around(img, fr.x_px, mirror_y, 1), 0.85 * mean_around(f0, fr.x_px, mirror_y, 1) + 0.15 * 25, 2);
  }
  EXPECT_GE(mirrors, 1);
}

// Front light with limb darkening 0.51: thresholded half way between the background (40) and the centre
// (215), the blob's radius is where 215 ((1 - L) + L cos) crosses the threshold: cos = sqrt(1 - (d/r)^2),
// i.e. ~2% inside the edge. The highlight adds its level up and left of the centre.
TEST(SynthScene, LimbDarkeningShrinksTheBlobAndTheHighlightSits) {
  SynthCamera c = small_camera();
  c.front_lit = true;
  c.scene.hold_frames = 2;  // at rest: no blur
  c.scene.limb_darkening = 0.51;
  c.frames = 1;
  SynthPhysics p = small_drop(0.02);
  p.diameter_m = 0.008;  // radius 40 px
  auto r = render(p, c, "limb");
  const TruthFrame& f = r->truth.frames[0];
  const double threshold = (40 + 215) / 2.0;
  const double mu = (threshold / 215 - 0.49) / 0.51, d_expected = 40 * std::sqrt(1 - mu * mu);
  Blob b = threshold_blob(r->frame(0), threshold, false, around(f.x_px, f.y_px, 46));
  const double radius = std::sqrt(b.area / M_PI);
  EXPECT_NEAR(radius, d_expected, 0.12);
  EXPECT_NEAR(radius / 40, 0.98, 0.004);  // "shrinks by ~2%"
  EXPECT_NEAR(b.centre.x, f.x_px, 0.1);
  EXPECT_NEAR(b.centre.y, f.y_px, 0.1);

  c.scene.specular = 40;
  auto h = render(p, c, "specular");
  cv::Mat img = h->frame(0);
  // At the highlight's centre (-0.3 r, -0.35 r) the shading is (0.49 + 0.51 cos) * 215, plus 40; at the
  // mirror point (+0.3 r, +0.35 r) the same shading without it (the Gaussian's tail there is e^-9.4).
  const double cos_h = std::sqrt(1 - (0.09 + 0.1225)), shaded = (0.49 + 0.51 * cos_h) * 215;
  EXPECT_NEAR(mean_around(img, f.x_px - 12, f.y_px - 14, 0), shaded + 40, 4);
  EXPECT_NEAR(mean_around(img, f.x_px + 12, f.y_px + 14, 0), shaded, 4);
}

// Lens distortion: the particle held off the centre appears where x_d = x_u (1 + k1 r^2) puts it (r in
// units of f = width from the centre); the truth keeps the undistorted position.
TEST(SynthScene, DistortionMovesThePointAsTheFormulaSays) {
  SynthCamera c = small_camera();
  c.width = 640, c.height = 480, c.plate_rows = 30;
  c.scene.hold_frames = 1;
  c.frames = 1;
  SynthPhysics p = small_drop(0.02);
  p.x_release_m = 0.022;  // 220 px right of the centre
  auto plain = render(p, c, "lens0");
  c.scene.distortion_k1 = -0.1;
  auto bent = render(p, c, "lens1");
  const TruthFrame& f = bent->truth.frames[0];
  EXPECT_NEAR(f.x_px, plain->truth.frames[0].x_px, 1e-12);  // truth undistorted
  const double xn = (f.x_px - 320) / 640, yn = (f.y_px - 240) / 640, g = 1 - 0.1 * (xn * xn + yn * yn);
  const double xd = 320 + 640 * xn * g, yd = 240 + 640 * yn * g;
  EXPECT_GT(std::hypot(xd - f.x_px, yd - f.y_px), 1.5);  // a visible shift
  Blob b0 = threshold_blob(plain->frame(0), (25 + 120) / 2.0, true, around(f.x_px, f.y_px, 26));
  Blob b1 = threshold_blob(bent->frame(0), (25 + 120) / 2.0, true, around(xd, yd, 26));
  EXPECT_NEAR(b0.centre.x, f.x_px, 0.1);
  EXPECT_NEAR(b1.centre.x, xd, 0.15);
  EXPECT_NEAR(b1.centre.y, yd, 0.15);
  EXPECT_NEAR(f.x_image_px, xd, 1e-9);
  EXPECT_NEAR(bent->json["distortion"]["k1"].get<double>(), -0.1, 0);
  EXPECT_EQ(bent->json["distortion"]["f_px"].get<double>(), 640);
}

// Gain drift: the background's level follows 1 + A sin(2 pi k / frames).
TEST(SynthScene, GainDriftFollowsTheSine) {
  SynthCamera c = small_camera();
  c.scene.gain_drift = 0.1;
  c.frames = 40;
  auto r = render(small_drop(0.02), c, "gain");
  for (int k : {0, 10, 30}) {
    const double expected = 1 + 0.1 * std::sin(2 * M_PI * k / 40);
    EXPECT_NEAR(r->truth.frames[k].gain, expected, 1e-12);
    EXPECT_NEAR(cv::mean(r->frame(k)(cv::Rect(0, 0, 40, 40)))[0], 210 * expected, 0.5) << k;
  }
}

// Distractors: a dark blob beside the particle's path where the truth says (never touching the particle),
// and a hand entering from the right in the last quarter.
TEST(SynthScene, DistractorsWhereTruthSays) {
  SynthCamera c = small_camera();
  c.width = 400;
  c.scene.distractor = "both";
  c.fps = 1000;
  c.frames = 80;
  auto r = render(small_drop(0.02), c, "distractor");
  const auto& t = r->truth;
  for (int k : {0, 40, 79}) {
    const TruthFrame& f = t.frames[k];
    EXPECT_NEAR(mean_around(r->frame(k), f.distractor_x_px, f.distractor_y_px), 30, 3) << k;
    EXPECT_GT(std::hypot(f.distractor_x_px - f.x_px, f.distractor_y_px - f.y_px), 2.5 * 20) << k;
  }
  EXPECT_FALSE(t.frames[59].hand_in_view);
  EXPECT_TRUE(t.frames[79].hand_in_view);
  // The hand's arm reaches the right edge at the palm's row: dark (40) in the last frame, background before.
  EXPECT_NEAR(mean_around(r->frame(79), c.width - 3, t.frames[79].hand_y_px), 40, 3);
  EXPECT_NEAR(mean_around(r->frame(0), c.width - 3, t.frames[79].hand_y_px), 210, 3);
}

// The end of the motion: the particle comes to rest and stays in the last N frames, on the contact row;
// or it rolls out of view.
TEST(SynthScene, RestAtTheEndAndRollOut) {
  SynthCamera c = small_camera();
  c.fps = 500;
  c.scene.rest_frames = 12;
  auto r = render(small_drop(0.02, "0.4"), c, "rest");
  const auto& t = r->truth;
  ASSERT_GE(t.rest_start_frame, 0);
  EXPECT_EQ(static_cast<long>(t.frames.size()), t.rest_start_frame + 12);
  ASSERT_FALSE(t.bounces.empty());
  EXPECT_TRUE(t.bounces.back().rest_after);
  const double rest_y = (c.height - c.plate_rows) - 20.0;
  for (long k = t.rest_start_frame; k < static_cast<long>(t.frames.size()); ++k) {
    EXPECT_EQ(t.frames[k].state, "rest");
    EXPECT_NEAR(t.frames[k].y_px, rest_y, 1e-6);
  }
  Blob b = threshold_blob(r->frame(t.frames.size() - 1), (25 + 50) / 2.0, true, cv::Rect(0, 0, c.width, 360));
  EXPECT_NEAR(b.centre.x, c.width / 2.0, 0.15);
  EXPECT_NEAR(b.centre.y, rest_y, 0.2);
  EXPECT_EQ(r->json["rest_start_frame"].get<long>(), t.rest_start_frame);

  c.scene.rest_frames = 4;
  c.scene.roll_out_mps = 0.2;
  auto roll = render(small_drop(0.02, "0.4"), c, "roll");
  const auto& tr = roll->truth;
  EXPECT_EQ(tr.frames[tr.rest_start_frame + 4].state, "rolling");
  EXPECT_GT(tr.frames[tr.rest_start_frame + 6].x_px, tr.frames[tr.rest_start_frame].x_px + 1);
  EXPECT_EQ(tr.frames.back().state, "out_of_view");
  Blob gone = threshold_blob(roll->frame(tr.frames.size() - 1), (25 + 50) / 2.0, true, cv::Rect(0, 0, c.width, 360));
  EXPECT_EQ(gone.area, 0);
}

// Colour: 3-channel frames, the particle and the background in their colours (BGR in the file).
TEST(SynthScene, ColourFrames) {
  SynthCamera c = small_camera();
  c.format = "png";
  c.scene.colour = true;
  c.frames = 3;
  c.scene.hold_frames = 3;
  auto r = render(small_drop(0.02), c, "colour");
  cv::Mat img = r->frame(0);
  ASSERT_EQ(img.channels(), 3);
  EXPECT_EQ(r->json["camera"]["channels"].get<int>(), 3);
  const TruthFrame& f = r->truth.frames[0];
  cv::Scalar centre = cv::mean(img(around(f.x_px, f.y_px, 3)));
  EXPECT_NEAR(centre[2], 200, 2);  // R
  EXPECT_NEAR(centre[1], 35, 2);   // G
  EXPECT_NEAR(centre[0], 30, 2);   // B
  cv::Scalar wall = cv::mean(img(cv::Rect(0, 0, 20, 20)));
  EXPECT_NEAR(wall[2], 150, 1);
  EXPECT_NEAR(wall[0], 155, 1);
  c.format = "bmp";
  auto bmp = render(small_drop(0.02), c, "colour_bmp");
  EXPECT_EQ(bmp->frame(0).channels(), 3);
}

// A video file: reads back (through the same OpenCV) with the frame count, rate and size, and the
// particle where the truth says to within the codec's loss.
TEST(SynthScene, VideoReadsBack) {
  for (std::string format : {"mp4", "avi"}) {
    SynthCamera c = small_camera();
    c.width = 320, c.height = 240, c.plate_rows = 20, c.fps = 30, c.format = format, c.frames = 24;
    c.scene.colour = true;
    c.exposure_s = 1.0 / 250;
    SynthPhysics p = small_drop(0.005);
    p.diameter_m = 0.006;
    auto r = render(p, c, "video_" + format);
    const fs::path file = r->dir / ("video." + format);
    ASSERT_TRUE(fs::exists(file)) << format;
    auto opened = cor::image_io::open_video(file);
    ASSERT_TRUE(opened.video) << format;
    EXPECT_NEAR(opened.video->get(cv::CAP_PROP_FPS), 30, 0.01) << format;
    int n = 0;
    cv::Mat frame;
    while (opened.video->read(frame)) {
      ASSERT_EQ(frame.cols, 320);
      ASSERT_EQ(frame.rows, 240);
      ASSERT_EQ(frame.channels(), 3);
      if (n == 0) {
        // Frame 0: released at rest, at the release point. Red particle on grey: low green.
        cv::Mat green;
        cv::extractChannel(frame, green, 1);
        const TruthFrame& f = r->truth.frames[0];
        Blob b = threshold_blob(green, (35 + 150) / 2.0, true, around(f.x_px, f.y_px, 36));
        EXPECT_NEAR(b.centre.x, f.x_px, 0.5) << format;
        EXPECT_NEAR(b.centre.y, f.y_px, 0.5) << format;
      }
      ++n;
    }
    EXPECT_EQ(n, 24) << format;
  }
}

// The preset renders with every effect's truth present.
TEST(SynthScene, RealisticPresetHasEveryTruth) {
  SynthCamera c = small_camera();
  c.width = 320, c.height = 400;
  c.front_lit = true;
  c.scene = SynthScene::realistic();
  c.scene.rest_frames = 5;
  c.fps = 250;
  auto r = render(small_drop(0.02, "0.5"), c, "realistic");
  const auto& j = r->json;
  EXPECT_EQ(j["release_frame"].get<long>(), 20);
  EXPECT_FALSE(j["rest_start_frame"].is_null());
  EXPECT_EQ(j["camera"]["channels"].get<int>(), 3);
  EXPECT_NEAR(j["distortion"]["k1"].get<double>(), -0.05, 0);
  EXPECT_NEAR(j["mm_per_px"].get<double>(), 0.1, 0);
  EXPECT_NEAR(j["diameter_px"].get<double>(), 40, 1e-9);
  EXPECT_NEAR(j["diameter_mm"].get<double>(), 4, 1e-12);
  for (const auto& b : j["bounces"]) {
    EXPECT_TRUE(b.contains("contact_y_px"));
    EXPECT_TRUE(b.contains("cor_image"));
  }
  const auto& f = j["frames"][25];
  for (const char* key : {"state", "depth_m", "x_image_px", "gain", "releaser_bottom_y_px", "shadow_x_px",
                          "plate_shadow_x_px", "distractor_x_px", "hand_in_view"})
    EXPECT_TRUE(f.contains(key)) << key;
  EXPECT_EQ(r->frame(0).channels(), 3);
}

// Bad settings are named.
TEST(SynthScene, BadSettingsAreNamed) {
  auto fails_naming = [](SynthCamera c, SynthPhysics p, const std::string& setting) {
    const fs::path dir = cor::test::temp_path("synth_bad");
    try {
      render_drop_test(p, c, dir);
      ADD_FAILURE() << "no error for " << setting;
    } catch (const cor::UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(setting), std::string::npos) << e.what();
    }
    fs::remove_all(dir);
  };
  SynthCamera c = small_camera();
  c.frames = 2;
  c.scene.reflection = 0.2;
  fails_naming(c, small_drop(), "reflection");
  c = small_camera();
  c.frames = 2;
  c.scene.hold_frames = 5;
  fails_naming(c, small_drop(0.2), "hold_frames");  // held above the image
  c = small_camera();
  c.frames = 2;
  c.scene.distortion_k1 = -2;
  fails_naming(c, small_drop(), "distortion_k1");
  c = small_camera();
  c.frames = 2;
  c.scene.distractor = "cat";
  fails_naming(c, small_drop(), "distractor");
  c = small_camera();
  c.scene.rest_frames = 3;
  fails_naming(c, small_drop(0.02, "1"), "rest_frames");  // a COR of 1 never comes to rest
}
