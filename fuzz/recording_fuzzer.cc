// Fuzz target: recording files from outside (`cleanarena replay FILE`, `video FILE`, a dataset
// someone sends) through record::OpenRecording and ReadDemo of every demo it lists. Any input
// must end in a clean std::runtime_error / std::invalid_argument (naming what is wrong) or a
// trace; a crash, a sanitizer report, a hang or a leak is a finding — ours, or the HDF5
// library's (libhdf5 parses the file; its own errors are silenced and turned into exceptions).
//   scripts/dev fuzz [seconds]   libFuzzer, clang 14, ASan + UBSan
//   ctest -R fuzz.               replays fuzz/corpus/recording (any compiler)
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "record/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // the HDF5 C API reads files, not memory: one scratch file per process, rewritten per input
  static const std::string path =
      (std::filesystem::temp_directory_path() / ("cleanarena_recording_fuzz_" + std::to_string(getpid()) + ".hdf5")).string();
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    if (size > 0) std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  try {
    const cleanarena::record::Recording rec = cleanarena::record::OpenRecording(path);
    for (size_t i = 0; i < rec.demos.size() && i < 4; ++i) cleanarena::record::ReadDemo(path, rec.demos[i]);
  } catch (const std::exception&) {
  }
  return 0;
}
