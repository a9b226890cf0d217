#include "scene/volume_reader.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <type_traits>
#include <vector>

#include "scene/load_scene.h"

extern char** environ;

namespace hardline {

namespace {

// What the reader sends, in this machine's byte order (both ends are the same build), then
// `name_bytes` of name and dims.x * dims.y * dims.z floats.
struct WireHeader {
  char magic[8];
  uint32_t name_bytes;
  int32_t origin[3];
  int32_t dims[3];
  float background;
  float linear[9];
  float translation[3];
};
static_assert(std::is_trivially_copyable_v<WireHeader>);
constexpr char kMagic[8] = {'H', 'L', 'V', 'O', 'L', '0', '0', '1'};
constexpr uint32_t kMaxNameBytes = 1024;
constexpr size_t kMaxErrorBytes = 4096;  // of the reader's stderr, kept for the reason

bool write_all(int fd, const void* data, size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= size_t(w);
  }
  return true;
}

// Caps this process's address space and CPU time before it reads a byte of the file: the
// dense samples, as much again for OpenVDB's tree, and 1 GiB for the rest. Not under
// AddressSanitizer, whose shadow memory alone reserves terabytes of address space.
void limit_own_resources(size_t max_voxels) {
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define HARDLINE_NO_ADDRESS_LIMIT 1
#endif
#endif
#ifndef HARDLINE_NO_ADDRESS_LIMIT
  const rlim_t bytes = rlim_t(max_voxels) * sizeof(float) * 2 + (rlim_t(1) << 30);
  const rlimit as{bytes, bytes};
  setrlimit(RLIMIT_AS, &as);
#endif
#endif
  (void)max_voxels;
  const rlimit cpu{600, 601};
  setrlimit(RLIMIT_CPU, &cpu);
}

// Throws SceneError once the load is cancelled or past its deadline.
void check_time(const std::string& path, const VolumeReaderOptions& o, std::chrono::steady_clock::time_point deadline) {
  throw_if_cancelled(path, o.cancel);
  if (std::chrono::steady_clock::now() > deadline)
    throw SceneError(path, "reading the volume took longer than " + std::to_string(int(o.timeout_s)) + " s");
}

// The child's two pipes, read together: stdout's samples, stderr's reason (kept to a bound).
class ReaderPipes {
 public:
  ReaderPipes(int out, int err, const VolumeReaderOptions& o, std::chrono::steady_clock::time_point deadline)
      : out_(out), err_(err), options_(o), deadline_(deadline) {}
  ~ReaderPipes() {
    if (out_ >= 0) ::close(out_);
    if (err_ >= 0) ::close(err_);
  }
  // Reads exactly n bytes of stdout; false at its end. Throws SceneError on time out or cancel.
  bool read_exact(const std::string& path, void* data, size_t n) {
    char* p = static_cast<char*>(data);
    while (n > 0) {
      if (!wait_readable(path)) return false;
      if (out_ready_) {
        const ssize_t r = ::read(out_, p, n);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) {
          ::close(out_);
          out_ = -1;
          return false;
        }
        p += r;
        n -= size_t(r);
      }
    }
    return true;
  }
  // Drains both pipes to their ends; true when stdout had nothing more.
  bool drain(const std::string& path) {
    char c;
    const bool more = read_exact(path, &c, 1);
    if (out_ >= 0) {  // past what the header declared: the answer is malformed
      ::close(out_);
      out_ = -1;
    }
    while (err_ >= 0) wait_readable(path);
    return !more;
  }
  const std::string& errors() const { return errors_; }

 private:
  // Waits until stdout can be read (out_ready_) or, with stdout closed, until stderr ends;
  // stderr is read as it comes so that a chatty child never blocks on it.
  bool wait_readable(const std::string& path) {
    out_ready_ = false;
    for (;;) {
      check_time(path, options_, deadline_);
      pollfd fds[2] = {{out_, POLLIN, 0}, {err_, POLLIN, 0}};
      if (out_ < 0 && err_ < 0) return false;
      const int n = ::poll(fds, 2, 100);
      if (n < 0 && errno != EINTR) throw SceneError(path, "cannot read from the volume reader", std::strerror(errno));
      if (n <= 0) continue;
      if (err_ >= 0 && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) {
        char buf[512];
        const ssize_t r = ::read(err_, buf, sizeof buf);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) {
          ::close(err_);
          err_ = -1;
        } else if (errors_.size() < kMaxErrorBytes) {
          errors_.append(buf, std::min(size_t(r), kMaxErrorBytes - errors_.size()));
        }
      }
      if (out_ >= 0 && (fds[0].revents & (POLLIN | POLLHUP | POLLERR))) {
        out_ready_ = true;
        return true;
      }
      if (out_ < 0 && err_ < 0) return false;
    }
  }

  int out_, err_;
  const VolumeReaderOptions& options_;
  std::chrono::steady_clock::time_point deadline_;
  bool out_ready_ = false;
  std::string errors_;
};

// A spawned reader in a process group of its own: killed with everything it started, and
// reaped, unless it was waited for.
class ReaderProcess {
 public:
  explicit ReaderProcess(pid_t pid) : pid_(pid) {}
  ~ReaderProcess() {
    if (pid_ > 0) {
      ::kill(-pid_, SIGKILL);
      while (::waitpid(pid_, nullptr, 0) < 0 && errno == EINTR) {
      }
    }
  }
  // Its exit status, waiting no longer than the load may take (a reader that closed its
  // pipes and sleeps is killed like one that keeps them open).
  int wait(const std::string& path, const VolumeReaderOptions& o, std::chrono::steady_clock::time_point deadline) {
    for (;;) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        pid_ = -1;
        return status;
      }
      if (r < 0 && errno != EINTR) throw SceneError(path, "cannot wait for the volume reader", std::strerror(errno));
      check_time(path, o, deadline);
      ::poll(nullptr, 0, 5);
    }
  }

 private:
  pid_t pid_;
};

void check_header(const std::string& path, const WireHeader& h, size_t max_voxels, size_t& samples) {
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0 || h.name_bytes > kMaxNameBytes)
    throw SceneError(path, "the volume reader sent a malformed answer");
  samples = 1;
  for (int c = 0; c < 3; ++c) {
    if (h.dims[c] < 1 || __builtin_mul_overflow(samples, size_t(h.dims[c]), &samples) ||
        int64_t(h.origin[c]) + h.dims[c] - 1 > std::numeric_limits<int32_t>::max())
      throw SceneError(path, "the volume reader sent a malformed answer");
  }
  if (samples > max_voxels) throw SceneError(path, "the volume reader sent more samples than --max-voxels allows");
}

std::string reader_failure(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGXCPU) return "the volume reader ran out of CPU time";
    return std::string("the volume reader died (signal ") + std::to_string(sig) + ")";
  }
  return "the volume reader failed (exit status " + std::to_string(WEXITSTATUS(status)) + ")";
}

}  // namespace

std::shared_ptr<const VolumeData> load_vdb_isolated(const std::string& path, const VolumeReaderOptions& options) {
  int out[2], err[2];
  if (::pipe2(out, O_CLOEXEC) != 0) throw SceneError(path, "cannot start the volume reader", std::strerror(errno));
  if (::pipe2(err, O_CLOEXEC) != 0) {
    ::close(out[0]);
    ::close(out[1]);
    throw SceneError(path, "cannot start the volume reader", std::strerror(errno));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  // The pipes first: with the server's own 0 closed, a pipe end may be fd 0.
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err[1], 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addclosefrom_np(&actions, 3);  // no socket or file of the server's
  posix_spawnattr_t attributes;
  posix_spawnattr_init(&attributes);
  posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETPGROUP);  // a group of its own, killed whole
  posix_spawnattr_setpgroup(&attributes, 0);
  const std::string voxels = std::to_string(options.max_voxels);
  std::vector<char*> argv = {const_cast<char*>(options.program.c_str()), const_cast<char*>(path.c_str()),
                             const_cast<char*>(voxels.c_str()), nullptr};
  pid_t pid = -1;
  const int spawned = ::posix_spawn(&pid, options.program.c_str(), &actions, &attributes, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attributes);
  ::close(out[1]);
  ::close(err[1]);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                              std::chrono::duration<double>(options.timeout_s));
  ReaderPipes pipes(out[0], err[0], options, deadline);
  if (spawned != 0)
    throw SceneError(path, "cannot start the volume reader", options.program + ": " + std::strerror(spawned));
  ReaderProcess child(pid);

  WireHeader h{};
  auto v = std::make_shared<VolumeData>();
  size_t samples = 0;
  bool complete = false;
  if (pipes.read_exact(path, &h, sizeof h)) {
    check_header(path, h, options.max_voxels, samples);
    try {
      v->name.resize(h.name_bytes);
      v->values.resize(samples);
    } catch (const std::bad_alloc&) {
      throw SceneError(path, "no memory for the volume's " + std::to_string(samples) + " samples");
    }
    complete = pipes.read_exact(path, v->name.data(), h.name_bytes) &&
               pipes.read_exact(path, v->values.data(), samples * sizeof(float));
  }
  const bool ended = pipes.drain(path);
  const int status = child.wait(path, options, deadline);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 2) {  // refused: the reason, then the detail
    const std::string& e = pipes.errors();
    const size_t nl = e.find('\n');
    const std::string reason = e.substr(0, nl);
    throw SceneError(path, reason.empty() ? "cannot read the OpenVDB file" : reason,
                     nl == std::string::npos ? "" : e.substr(nl + 1, e.find_last_not_of('\n') - nl));
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) throw SceneError(path, reader_failure(status), pipes.errors());
  if (!complete || !ended) throw SceneError(path, "the volume reader sent a malformed answer");

  v->origin = glm::ivec3(h.origin[0], h.origin[1], h.origin[2]);
  v->dims = glm::ivec3(h.dims[0], h.dims[1], h.dims[2]);
  v->background = h.background;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) v->linear[c][r] = h.linear[c * 3 + r];
  v->translation = glm::vec3(h.translation[0], h.translation[1], h.translation[2]);
  check_volume_samples(path, *v);
  finish_volume(*v);
  return v;  // no native grid: the iso-surfaces build one from the samples
}

int run_volume_reader(const std::string& path, size_t max_voxels, int fd) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // a reader outlives no server
  if (::getppid() == 1) return 1;     // the server died before the line above
  limit_own_resources(max_voxels);
  std::string reason, detail;
  try {
    const std::shared_ptr<const VolumeData> v = load_vdb(path, VolumeLoadOptions{max_voxels});
    WireHeader h{};
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.name_bytes = uint32_t(std::min<size_t>(v->name.size(), kMaxNameBytes));
    for (int c = 0; c < 3; ++c) {
      h.origin[c] = v->origin[c];
      h.dims[c] = v->dims[c];
      h.translation[c] = v->translation[c];
      for (int r = 0; r < 3; ++r) h.linear[c * 3 + r] = v->linear[c][r];
    }
    h.background = v->background;
    if (!write_all(fd, &h, sizeof h) || !write_all(fd, v->name.data(), h.name_bytes) ||
        !write_all(fd, v->values.data(), v->values.size() * sizeof(float)))
      return 1;
    return 0;
  } catch (const SceneError& e) {
    reason = e.problem();
    detail = e.detail();
  } catch (const std::bad_alloc&) {
    reason = "the file asks for more memory than a volume of --max-voxels may take";
  } catch (const std::exception& e) {
    reason = "cannot read the OpenVDB file";
    detail = e.what();
  }
  std::replace(reason.begin(), reason.end(), '\n', ' ');  // one line: the reason
  std::fprintf(stderr, "%s\n%s\n", reason.c_str(), detail.c_str());
  return 2;
}

std::string sibling_program(const std::string& name) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return name;  // no /proc: looked up as it is
  return (self.parent_path() / name).string();
}

}  // namespace hardline
