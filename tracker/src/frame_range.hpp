#pragma once
// Views of another source (internal to the tracker): frames first..end-1 of it, with their own frame
// numbers (so their times) kept (TrackOptions::frames); or its frames turned by quarter turns
// (TrackOptions::quarter_turns_cw, orientation.hpp).
#include <memory>

#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {

// `writable_base` (the same source, or null) receives preload() and the channel mix set on the view.
std::unique_ptr<FrameSource> frame_range(const FrameSource& base, FrameSource* writable_base, size_t first, size_t end);

// Every frame turned `quarter_turns_cw` quarter turns clockwise (1-3): image positions are in the turned
// frames.
std::unique_ptr<FrameSource> turned_frames(const FrameSource& base, FrameSource* writable_base, int quarter_turns_cw);

}  // namespace cor::tracker
