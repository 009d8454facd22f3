#pragma once

/// Process-wide allocator settings for processes that serve large messages from worker threads
/// (EnvService replies of 0.1–60 MB, a robot driver's 2.15 MB camera frames).
///
/// glibc maps blocks that large afresh on every call and trims the heap after freeing them,
/// and gives each gRPC worker thread its own arena: every reply then faults its pages in
/// anew. Measured on a 2-core VM (perf, docs/platform.md#pitfalls): bench_grpc vector_64
/// 723 → 256 µs a step; a SimDriver Capture served on a gRPC thread 28–31 → 14–16 ms (the same
/// render and copies on the main thread: 13 ms).

namespace cleanarena::core {

/// Keeps blocks up to 64 MiB inside the heap (mallopt M_MMAP_THRESHOLD) and trims a heap only
/// when 256 MiB at its top are free (M_TRIM_THRESHOLD): the price is up to 256 MiB an arena
/// holds on to after a burst. Call before a server starts its threads; idempotent. Returns
/// false where the C library refused a setting.
bool KeepLargeBuffersInHeap();

}  // namespace cleanarena::core
