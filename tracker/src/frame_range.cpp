#include "frame_range.hpp"

#include <opencv2/core.hpp>

#include "cor/common/error.hpp"

namespace cor::tracker {
namespace {

// Everything as the base source has it; the views below change what they must.
class SourceView : public FrameSource {
 public:
  SourceView(const FrameSource& base, FrameSource* writable) : base_(base), writable_(writable) {}
  size_t size() const override { return base_.size(); }
  long frame_number(size_t i) const override { return base_.frame_number(i); }
  cv::Mat read(size_t i) const override { return base_.read(i); }
  cv::Mat read_native(size_t i) const override { return base_.read_native(i); }
  bool read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const override {
    return base_.read_rows(i, bands, frame);
  }
  bool reads_part_of_frames() const override { return base_.reads_part_of_frames(); }
  bool random_access() const override { return base_.random_access(); }
  double full_scale() const override { return base_.full_scale(); }
  std::optional<double> fps() const override { return base_.fps(); }
  std::string describe(size_t i) const override { return base_.describe(i); }
  std::string description() const override { return base_.description(); }
  std::vector<std::pair<std::string, std::string>> metadata() const override { return base_.metadata(); }
  bool colour() const override { return base_.colour(); }
  void preload(const std::function<void(size_t, size_t)>& progress) override {
    if (writable_) writable_->preload(progress);
  }

 protected:
  void channel_mix_changed() override {
    if (writable_) writable_->set_channel_mix(channel_mix());
  }
  const FrameSource& base_;

 private:
  FrameSource* writable_;
};

class FrameRange : public SourceView {
 public:
  FrameRange(const FrameSource& base, FrameSource* writable, size_t first, size_t end)
      : SourceView(base, writable), first_(first), end_(end) {}
  size_t size() const override { return end_ - first_; }
  long frame_number(size_t i) const override { return base_.frame_number(first_ + i); }
  cv::Mat read(size_t i) const override { return base_.read(first_ + i); }
  cv::Mat read_native(size_t i) const override { return base_.read_native(first_ + i); }
  bool read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const override {
    return base_.read_rows(first_ + i, bands, frame);
  }
  std::string describe(size_t i) const override { return base_.describe(first_ + i); }
  std::string description() const override {
    return base_.description() + " frames " + std::to_string(first_) + ":" + std::to_string(end_);
  }

 private:
  size_t first_, end_;
};

// Rows of a turned frame are columns of the stored one: frames are read whole, then turned.
class TurnedFrames : public SourceView {
 public:
  TurnedFrames(const FrameSource& base, FrameSource* writable, int turns)
      : SourceView(base, writable),
        code_(turns == 1 ? cv::ROTATE_90_CLOCKWISE : turns == 2 ? cv::ROTATE_180 : cv::ROTATE_90_COUNTERCLOCKWISE) {}
  cv::Mat read(size_t i) const override { return turned(base_.read(i)); }
  cv::Mat read_native(size_t i) const override { return turned(base_.read_native(i)); }
  bool read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const override {
    return FrameSource::read_rows(i, bands, frame);  // the whole frame, through read()
  }
  bool reads_part_of_frames() const override { return false; }
  std::string description() const override {
    return base_.description() + " turned " + std::to_string(code_ == cv::ROTATE_90_CLOCKWISE ? 90 : code_ == cv::ROTATE_180 ? 180 : 270) +
           " deg clockwise";
  }

 private:
  cv::Mat turned(const cv::Mat& frame) const {
    cv::Mat out;
    cv::rotate(frame, out, code_);
    return out;
  }
  cv::RotateFlags code_;
};
}  // namespace

std::unique_ptr<FrameSource> frame_range(const FrameSource& base, FrameSource* writable_base, size_t first, size_t end) {
  end = std::min(end, base.size());
  if (first >= end)
    throw SettingError("frames", std::to_string(first) + ":" + std::to_string(end) + " holds no frame (the source has " +
                                     std::to_string(base.size()) + ")");
  return std::make_unique<FrameRange>(base, writable_base, first, end);
}

std::unique_ptr<FrameSource> turned_frames(const FrameSource& base, FrameSource* writable_base, int quarter_turns_cw) {
  if (quarter_turns_cw < 1 || quarter_turns_cw > 3)
    throw SettingError("quarter_turns_cw", "1-3 quarter turns clockwise (got " + std::to_string(quarter_turns_cw) + ")");
  return std::make_unique<TurnedFrames>(base, writable_base, quarter_turns_cw);
}

}  // namespace cor::tracker
