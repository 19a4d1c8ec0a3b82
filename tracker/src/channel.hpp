#pragma once
// Which one channel of a colour recording the tracker works on (internal to the tracker).
#include <string>

#include "cor/tracker/frame_source.hpp"

namespace cor::tracker {

struct ChannelChoice {
  ChannelMix mix;
  std::string reason;  // for summary.json and the warnings
};

// Samples frames spread over the recording, takes their per-pixel median colour, and looks at what
// changes: a shadow darkens the background along its own colour, a coloured particle moves the colour
// off it. When the changes off the background's colour make a particle stand out at least half as well
// as the grey levels do, the frames are projected on the mean such change (with the background's colour
// direction removed, so that shadows and exposure changes vanish); otherwise grey. Grey for
// monochrome sources.
ChannelChoice choose_channel(const FrameSource& source, int samples);

}  // namespace cor::tracker
