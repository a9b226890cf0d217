// Fuzzes load_vdb (scene/volume.h) as hardline-vdb-reader runs it (volume_reader.h): a bad
// .vdb must end in SceneError ("missing/corrupt file, no float grid, empty grid, non-affine
// transform, too large") or, for an allocation past the reader's address-space cap, in
// std::bad_alloc; anything else thrown, and any sanitizer report outside OpenVDB's tree
// reads (tests/fuzz/vdb.lsan.supp), is a finding.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <new>

// The reader caps its address space, so there an allocation OpenVDB asks of a hostile
// header (a 4 GiB metadata string, a 30 GB stream buffer) fails with std::bad_alloc and the
// file is refused. ASan's operator new reports such a failure as a fatal out-of-memory
// instead of throwing, so this binary's own operator new (OpenVDB, a shared library, calls
// it too) throws past the same order of size, as the reader's would.
namespace {
constexpr size_t kReaderCap = size_t(3) << 30;

void* allocate(size_t n) {
  if (n > kReaderCap) throw std::bad_alloc();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}

void* allocate_aligned(size_t n, std::align_val_t a) {
  if (n > kReaderCap) throw std::bad_alloc();
  const size_t align = std::max(sizeof(void*), size_t(a));
  if (void* p = std::aligned_alloc(align, (std::max<size_t>(n, 1) + align - 1) / align * align)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(size_t n) { return allocate(n); }
void* operator new[](size_t n) { return allocate(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  try { return allocate(n); } catch (const std::bad_alloc&) { return nullptr; }
}
void* operator new[](size_t n, const std::nothrow_t&) noexcept {
  try { return allocate(n); } catch (const std::bad_alloc&) { return nullptr; }
}
void* operator new(size_t n, std::align_val_t a) { return allocate_aligned(n, a); }
void* operator new[](size_t n, std::align_val_t a) { return allocate_aligned(n, a); }
void* operator new(size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  try { return allocate_aligned(n, a); } catch (const std::bad_alloc&) { return nullptr; }
}
void* operator new[](size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  try { return allocate_aligned(n, a); } catch (const std::bad_alloc&) { return nullptr; }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }

#include "fuzz_support.h"
#include "scene/load_scene.h"
#include "scene/volume.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = hardline::fuzz::write_temp(data, size, ".vdb");
  hardline::VolumeLoadOptions options;
  options.max_voxels = size_t(1) << 24;  // 64 MiB of samples at most
  try {
    const auto volume = hardline::load_vdb(path, options);
    (void)volume;
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "loaded\n");
  } catch (const hardline::SceneError& e) {
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "SceneError: %s\n", e.what());
  } catch (const std::bad_alloc&) {  // the reader refuses the file the same way
    if (hardline::fuzz::verbose()) std::fprintf(stderr, "bad_alloc\n");
  }
  return 0;
}
