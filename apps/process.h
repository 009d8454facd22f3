#pragma once

/// Running a helper program (the plot script) without a shell: the arguments reach it as they
/// are, so a path with quotes or `$(...)` in it is a path, never a command.

#include <string>
#include <vector>

namespace cleanarena::apps {

/// Runs argv[0] (an absolute path) with argv, waits for it and returns its exit status; -1
/// when it could not be started or did not exit normally. With `quiet` its stdout goes to
/// /dev/null; stderr stays the caller's.
int RunProgram(const std::vector<std::string>& argv, bool quiet);

}  // namespace cleanarena::apps
