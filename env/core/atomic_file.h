#pragma once

/// Files that are never seen half-written: the contents go to a temporary file in the same
/// directory, which is flushed and renamed over the target (DESIGN §6).

#include <string>
#include <string_view>

namespace cleanarena::core {

/// Writes `contents` to `path` atomically, creating parent directories. Throws
/// std::runtime_error naming the path and the system error on failure; the target is then
/// untouched.
void WriteFileAtomically(const std::string& path, std::string_view contents);

}  // namespace cleanarena::core
