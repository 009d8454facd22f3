#pragma once

/// Running a helper program (the plot script) without a shell: the arguments reach it as they
/// are, so a path with quotes or `$(...)` in it is a path, never a command.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace cleanarena::apps {

/// Runs argv[0] (an absolute path) with argv, waits for it and returns its exit status; -1
/// when it could not be started or did not exit normally. With `quiet` its stdout goes to
/// /dev/null; stderr stays the caller's.
int RunProgram(const std::vector<std::string>& argv, bool quiet);

/// Runs `fn` in a forked child of this (single-threaded) process whose address space is
/// limited to `memory_bytes` and which is killed after `seconds`: "" when fn returned, else
/// what happened — "threw: <what>", "was killed by signal 11 (Segmentation fault)", "did not
/// finish within 60 s", "ran out of memory (...)". For parsing files a library may break on
/// (docs/recording.md#untrusted-files): the caller goes on in-process only when the child came
/// through, so a crafted file ends the child, never the caller.
std::string RunIsolated(const std::function<void()>& fn, int64_t memory_bytes, int seconds);

/// Reads a recording and every demo of it (record::OpenRecording, ReadDemo) as a replay or a
/// video would, in a child (RunIsolated: 4 GiB, 10 minutes), ignoring what they throw (refusals
/// the caller, reading it again, reports itself): "" when the child came through, else how the
/// read ended it — a crash, a hang or a blow-up inside the HDF5 library.
std::string ReadRecordingIsolated(const std::string& path);

}  // namespace cleanarena::apps
