#include "env/core/allocator.h"

#include <malloc.h>

namespace cleanarena::core {

bool KeepLargeBuffersInHeap() {
  constexpr int kMiB = 1 << 20;
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, 64 * kMiB) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, 256 * kMiB) == 1;
  return mmap_ok && trim_ok;
}

}  // namespace cleanarena::core
