#include "frame_range.hpp"

#include "cor/common/error.hpp"

namespace cor::tracker {
namespace {

class FrameRange : public FrameSource {
 public:
  FrameRange(const FrameSource& base, FrameSource* writable, size_t first, size_t end)
      : base_(base), writable_(writable), first_(first), end_(end) {}
  size_t size() const override { return end_ - first_; }
  long frame_number(size_t i) const override { return base_.frame_number(first_ + i); }
  cv::Mat read(size_t i) const override { return base_.read(first_ + i); }
  cv::Mat read_native(size_t i) const override { return base_.read_native(first_ + i); }
  bool read_rows(size_t i, std::span<const cv::Range> bands, cv::Mat& frame) const override {
    return base_.read_rows(first_ + i, bands, frame);
  }
  bool reads_part_of_frames() const override { return base_.reads_part_of_frames(); }
  bool random_access() const override { return base_.random_access(); }
  double full_scale() const override { return base_.full_scale(); }
  std::optional<double> fps() const override { return base_.fps(); }
  std::string describe(size_t i) const override { return base_.describe(first_ + i); }
  std::string description() const override {
    return base_.description() + " frames " + std::to_string(first_) + ":" + std::to_string(end_);
  }
  std::vector<std::pair<std::string, std::string>> metadata() const override { return base_.metadata(); }
  bool colour() const override { return base_.colour(); }
  void preload(const std::function<void(size_t, size_t)>& progress) override {
    if (writable_) writable_->preload(progress);
  }

 protected:
  void channel_mix_changed() override {
    if (writable_) writable_->set_channel_mix(channel_mix());
  }

 private:
  const FrameSource& base_;
  FrameSource* writable_;
  size_t first_, end_;
};
}  // namespace

std::unique_ptr<FrameSource> frame_range(const FrameSource& base, FrameSource* writable_base, size_t first, size_t end) {
  end = std::min(end, base.size());
  if (first >= end)
    throw SettingError("frames", std::to_string(first) + ":" + std::to_string(end) + " holds no frame (the source has " +
                                     std::to_string(base.size()) + ")");
  return std::make_unique<FrameRange>(base, writable_base, first, end);
}

}  // namespace cor::tracker
