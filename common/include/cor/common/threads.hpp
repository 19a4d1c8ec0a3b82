#pragma once
// How many threads a module's OpenMP loops may use.

namespace cor {

// requested > 0: requested; otherwise the cores OpenMP offers (1 in a build without OpenMP).
int available_threads(int requested);

}  // namespace cor
