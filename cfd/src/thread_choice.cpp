#include "cor/cfd/thread_choice.hpp"

#include <algorithm>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace cor::cfd {

int available_threads(int requested) {
#ifdef _OPENMP
  if (requested <= 0) return std::max(1, omp_get_max_threads());
#endif
  return std::max(1, requested);
}

}  // namespace cor::cfd
