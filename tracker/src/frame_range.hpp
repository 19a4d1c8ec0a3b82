#pragma once
// Frames first..end-1 of another source, with their own frame numbers (so their times) kept
// (internal to the tracker: TrackOptions::frames).
#include <memory>

#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {

// `writable_base` (the same source, or null) receives the channel mix set on the range.
std::unique_ptr<FrameSource> frame_range(const FrameSource& base, FrameSource* writable_base, size_t first, size_t end);

}  // namespace cor::tracker
