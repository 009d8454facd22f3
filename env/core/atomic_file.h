#pragma once

/// Whole-file reads and writes. Writes are never seen half-written: the contents go to a temporary
/// file in the same directory, which is flushed and renamed over the target
/// (docs/architecture.md#errors).

#include <string>
#include <string_view>

namespace cleanarena::core {

/// Writes `contents` to `path` atomically, creating parent directories. Throws
/// std::runtime_error naming the path and the system error on failure; the target is then
/// untouched.
void WriteFileAtomically(const std::string& path, std::string_view contents);

/// The whole contents of `path`. Throws std::invalid_argument naming `what` (the flag or field
/// the path came from), the path and the system error when it cannot be read.
std::string ReadFile(const std::string& path, const std::string& what);

}  // namespace cleanarena::core
