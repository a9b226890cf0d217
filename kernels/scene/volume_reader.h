#pragma once
// Reading a .vdb in a process of its own (the hardline-vdb-reader program). OpenVDB leaks part
// of a tree it gives up on and allocates whatever length a file declares before reading it,
// so a server reads volume files in a child whose memory, CPU time and wall time it bounds,
// which it can kill, and from which it takes back only the dense samples, checked again here.
#include <atomic>
#include <cstddef>
#include <memory>
#include <string>

#include "scene/volume.h"

namespace hardline {

struct VolumeReaderOptions {
  std::string program;            // the reader's path (hardline-vdb-reader)
  size_t max_voxels = size_t(1) << 28;
  double timeout_s = 600.0;       // wall time before the reader is killed
  const std::atomic<bool>* cancel = nullptr;  // set: the reader is killed, the load refused
};

// Loads `path` through `options.program`. Throws SceneError: what the reader refused (its
// reason), a reader that died, ran out of time or was cancelled, or an answer that does not
// hold up (malformed, past max_voxels, values that are not finite).
std::shared_ptr<const VolumeData> load_vdb_isolated(const std::string& path, const VolumeReaderOptions& options);

// The reader's side: bounds its own memory and CPU time by max_voxels, loads `path`
// (load_vdb) and writes the samples to `fd`. Returns the exit status: 0 sent, 2 refused (the
// reason on stderr's first line, the loader's detail after it).
int run_volume_reader(const std::string& path, size_t max_voxels, int fd);

// The path of program `name` in the folder of the running executable, where the build and an
// install put hardline-vdb-reader beside hardline (a missing one fails at its first use).
std::string sibling_program(const std::string& name);

}  // namespace hardline
