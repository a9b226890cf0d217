// The one translation unit that includes OpenVDB (TOOLCHAIN.md): .vdb loading and
// iso-surface extraction. Everything else works on the dense VolumeData.
#include "scene/volume.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <mutex>
#include <utility>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/parallel_for.h>

#include "scene/load_scene.h"

namespace hardline {

namespace {

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

// The dense sample box of `box` (the active voxels and a one-sample apron), in 64 bits: a
// file's coordinates may span all of int32, whose extents overflow 32-bit arithmetic. Refused
// past `max_voxels` samples, or where a sample would lie outside int32.
void dense_sample_box(const std::string& path, const openvdb::CoordBBox& box, size_t max_voxels, glm::ivec3& origin,
                      glm::ivec3& dims) {
  uint64_t extent[3];
  uint64_t samples = 1;
  bool over = false;
  for (int c = 0; c < 3; ++c) {
    const int64_t lo = int64_t(box.min()[c]) - 1, hi = int64_t(box.max()[c]) + 1;
    if (lo < std::numeric_limits<int32_t>::min() || hi > std::numeric_limits<int32_t>::max() || hi < lo)
      throw SceneError(path, "the active voxels reach the edge of the index space (coordinates near +/-2^31)");
    extent[c] = uint64_t(hi - lo + 1);
    over = over || extent[c] > max_voxels || __builtin_mul_overflow(samples, extent[c], &samples);
    origin[c] = int32_t(lo);
  }
  if (over || samples > max_voxels)
    throw SceneError(path, "the active box " + std::to_string(extent[0] - 2) + "x" + std::to_string(extent[1] - 2) +
                               "x" + std::to_string(extent[2] - 2) + " is over the limit of " +
                               std::to_string(max_voxels) + " voxels (--max-voxels)");
  dims = glm::ivec3(int(extent[0]), int(extent[1]), int(extent[2]));
}

glm::vec3 to_world(const VolumeData& v, const glm::vec3& index) { return v.linear * index + v.translation; }

// A sparse grid from dense samples (x fastest), index (0,0,0) at the first sample.
openvdb::FloatGrid::Ptr grid_from_dense(const std::vector<float>& values, const glm::ivec3& dims, float background,
                                        const glm::mat3& linear, const glm::vec3& translation) {
  init_openvdb();
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(background);
  const openvdb::CoordBBox box(openvdb::Coord(0, 0, 0), openvdb::Coord(dims.x - 1, dims.y - 1, dims.z - 1));
  openvdb::tools::Dense<const float, openvdb::tools::LayoutXYZ> dense(box, values.data());
  openvdb::tools::copyFromDense(dense, *grid, 0.0f);
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) m(c, r) = linear[c][r];  // OpenVDB: row vectors, world = index * M
  for (int r = 0; r < 3; ++r) m(3, r) = translation[r];
  grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
  return grid;
}

openvdb::FloatGrid::ConstPtr native_grid(const VolumeData& v) {
  if (v.native) return std::static_pointer_cast<const openvdb::FloatGrid>(v.native);
  // A volume made in memory (tests).
  return grid_from_dense(v.values, v.dims, v.background, v.linear, v.linear * glm::vec3(v.origin) + v.translation);
}

// Box-filtered by f per axis; the returned grid's index i' is the block starting at f i'.
openvdb::FloatGrid::ConstPtr downsampled_grid(const VolumeData& v, int f) {
  const glm::ivec3 d = (v.dims + glm::ivec3(f - 1)) / f;
  std::vector<float> out(size_t(d.x) * size_t(d.y) * size_t(d.z), v.background);
  const float inv = 1.0f / float(f * f * f);
  tbb::parallel_for(0, d.z, [&](int kz) {
    for (int jy = 0; jy < d.y; ++jy)
      for (int ix = 0; ix < d.x; ++ix) {
        float sum = 0.0f;
        for (int k = kz * f; k < kz * f + f; ++k)
          for (int j = jy * f; j < jy * f + f; ++j)
            for (int i = ix * f; i < ix * f + f; ++i)
              sum += (i < v.dims.x && j < v.dims.y && k < v.dims.z) ? v.at(i, j, k) : v.background;
        out[(size_t(kz) * size_t(d.y) + size_t(jy)) * size_t(d.x) + size_t(ix)] = sum * inv;
      }
  });
  const glm::vec3 centre = glm::vec3(v.origin) + glm::vec3(0.5f * float(f - 1));
  return grid_from_dense(out, d, v.background, v.linear * float(f), v.linear * centre + v.translation);
}

}  // namespace

Bounds VolumeData::world_bounds() const {
  Bounds b;
  if (dims.x <= 0 || dims.y <= 0 || dims.z <= 0) return b;
  const glm::vec3 lo(origin), hi(origin + dims - glm::ivec3(1));
  for (int c = 0; c < 8; ++c)
    b.extend(to_world(*this, {(c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z}));
  return b;
}

namespace {

// Per cell of a grid of `side`-sample cells (`count` per axis), min and max over the samples
// from side * c - 1 to side * c + side + 1 on each axis, clamped to the volume. Separably:
// per layer of cells, the x-window of every row of its sample layers, folded over those
// layers, then the y-window.
void neighbourhood_ranges(const VolumeData& v, int side, const glm::ivec3& count, std::vector<float>& min_out,
                          std::vector<float>& max_out) {
  const size_t per_layer = size_t(count.x) * size_t(count.y);
  min_out.assign(per_layer * size_t(count.z), 0.0f);
  max_out.assign(min_out.size(), 0.0f);
  const auto window = [side](int c, int n) {
    return std::pair{std::max(0, c * side - 1), std::min(n - 1, c * side + side + 1)};
  };
  tbb::parallel_for(0, count.z, [&](int cz) {
    const auto [k0, k1] = window(cz, v.dims.z);
    std::vector<float> lo(size_t(count.x) * size_t(v.dims.y), std::numeric_limits<float>::infinity());
    std::vector<float> hi(lo.size(), -std::numeric_limits<float>::infinity());
    for (int k = k0; k <= k1; ++k)
      for (int j = 0; j < v.dims.y; ++j) {
        const float* row = &v.values[v.index(0, j, k)];
        for (int cx = 0; cx < count.x; ++cx) {
          const auto [i0, i1] = window(cx, v.dims.x);
          float mn = row[i0], mx = row[i0];
          for (int i = i0 + 1; i <= i1; ++i) {
            mn = std::min(mn, row[i]);
            mx = std::max(mx, row[i]);
          }
          const size_t at = size_t(j) * size_t(count.x) + size_t(cx);
          lo[at] = std::min(lo[at], mn);
          hi[at] = std::max(hi[at], mx);
        }
      }
    for (int cy = 0; cy < count.y; ++cy) {
      const auto [j0, j1] = window(cy, v.dims.y);
      for (int cx = 0; cx < count.x; ++cx) {
        float mn = std::numeric_limits<float>::infinity(), mx = -mn;
        for (int j = j0; j <= j1; ++j) {
          mn = std::min(mn, lo[size_t(j) * size_t(count.x) + size_t(cx)]);
          mx = std::max(mx, hi[size_t(j) * size_t(count.x) + size_t(cx)]);
        }
        const size_t c = size_t(cz) * per_layer + size_t(cy) * size_t(count.x) + size_t(cx);
        min_out[c] = mn;
        max_out[c] = mx;
      }
    }
  });
}

}  // namespace

void finish_volume(VolumeData& v, bool values_are_active_only) {
  v.inverse = glm::inverse(v.linear);
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  size_t active = 0;
  for (float x : v.values)
    if (!values_are_active_only || x != v.background) {
      lo = std::min(lo, x);
      hi = std::max(hi, x);
      ++active;
    }
  if (active == 0) lo = hi = v.background;
  v.value_min = lo;
  v.value_max = hi;
  v.active_voxels = active;
  v.tf_lo = std::min(lo, v.background);
  v.tf_hi = std::max(hi, v.background);
  // A range so narrow that 1/(hi - lo) overflows normalises as an empty one.
  if (!(v.tf_hi > v.tf_lo) || !std::isfinite(1.0f / (v.tf_hi - v.tf_lo)))
    v.tf_hi = v.tf_lo + std::max(1.0f, std::abs(v.tf_lo) * 1e-6f);
  v.histogram.assign(kVolumeHistogramBins, 0);
  const float scale = float(kVolumeHistogramBins) / (v.tf_hi - v.tf_lo);
  for (float x : v.values)
    if (!values_are_active_only || x != v.background)
      ++v.histogram[size_t(std::clamp(int((x - v.tf_lo) * scale), 0, kVolumeHistogramBins - 1))];

  // Bricks and step blocks over the sample positions [0, dims - 1]: cell c of side n covers
  // [nc, nc + n) and its range is over samples nc - 1 .. nc + n + 1 (the trilinear apron,
  // and a step's front).
  const glm::ivec3 cells = glm::max(v.dims - glm::ivec3(1), glm::ivec3(1));
  v.bricks = (cells + glm::ivec3(kBrickSize - 1)) / kBrickSize;
  neighbourhood_ranges(v, kBrickSize, v.bricks, v.brick_min, v.brick_max);
  v.step_blocks = (cells + glm::ivec3(kStepBlock - 1)) / kStepBlock;
  neighbourhood_ranges(v, kStepBlock, v.step_blocks, v.step_block_min, v.step_block_max);
}

void check_volume_samples(const std::string& path, const VolumeData& v) {
  if (!(std::abs(glm::determinant(v.linear)) > 1e-20f) || !std::isfinite(glm::determinant(v.linear)))
    throw SceneError(path, "grid '" + v.name + "' has a singular transform");
  for (int c = 0; c < 3; ++c)
    if (!std::isfinite(v.translation[c])) throw SceneError(path, "grid '" + v.name + "' has a singular transform");
  constexpr float kMaxMagnitude = 1e30f;
  if (!(std::abs(v.background) <= kMaxMagnitude))
    throw SceneError(path, "grid '" + v.name + "' has a background that is not finite or beyond +/-1e30");
  for (float x : v.values) {
    if (!std::isfinite(x))
      throw SceneError(path, "grid '" + v.name + "' holds a value that is not finite (NaN or Inf)");
    if (!(std::abs(x) <= kMaxMagnitude))
      throw SceneError(path, "grid '" + v.name + "' holds a value beyond +/-1e30, which is not supported");
  }
}

std::shared_ptr<const VolumeData> load_vdb(const std::string& path, const VolumeLoadOptions& options) {
  init_openvdb();
  openvdb::FloatGrid::Ptr grid;
  try {
    // Read through a stream that throws when the file runs out: OpenVDB's readers loop over
    // counts taken from the file without checking the stream (a tile count of 2^31 read
    // past the end of an 8 KB file never returned).
    std::ifstream in(path, std::ios::binary);
    if (!in) throw SceneError(path, "cannot open the file for reading");
    in.exceptions(std::ios::failbit | std::ios::badbit);
    openvdb::io::Stream stream(in, /*delayLoad=*/false);
    openvdb::GridPtrVecPtr meta = stream.getGrids();
    std::string chosen;
    std::string names;
    for (const openvdb::GridBase::Ptr& g : *meta) {
      names += (names.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
      if (!g->isType<openvdb::FloatGrid>()) continue;
      if (g->getName() == "density") {
        chosen = "density";
        break;
      }
      if (chosen.empty()) chosen = g->getName();
    }
    if (meta->empty()) throw SceneError(path, "the .vdb file holds no grids");
    if (chosen.empty() && !meta->empty())
      throw SceneError(path, "no float grid in the file (grids: " + names + ")");
    for (const openvdb::GridBase::Ptr& g : *meta)
      if (g->getName() == chosen) grid = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
  } catch (const SceneError&) {
    throw;
  } catch (const std::ios_base::failure& e) {
    throw SceneError(path, "the file ends before the data it declares (truncated or corrupt)", e.what());
  } catch (const openvdb::Exception& e) {
    throw SceneError(path, "cannot read the OpenVDB file", e.what());
  } catch (const std::exception& e) {
    throw SceneError(path, "cannot read the OpenVDB file", e.what());
  }
  if (!grid) throw SceneError(path, "cannot read the float grid");
  if (!grid->transform().isLinear())
    throw SceneError(path, "grid '" + grid->getName() + "' has a non-linear (frustum) transform, not supported");
  const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
  if (box.empty() || grid->activeVoxelCount() == 0)
    throw SceneError(path, "grid '" + grid->getName() + "' has no active voxels (nothing to render)");

  auto v = std::make_shared<VolumeData>();
  v->name = grid->getName();
  v->background = grid->background();
  dense_sample_box(path, box, options.max_voxels, v->origin, v->dims);
  const size_t samples = size_t(v->dims.x) * size_t(v->dims.y) * size_t(v->dims.z);
  const openvdb::math::Mat4d m = grid->transform().baseMap()->getAffineMap()->getMat4();
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) v->linear[c][r] = float(m(c, r));
  for (int r = 0; r < 3; ++r) v->translation[r] = float(m(3, r));

  v->values.assign(samples, v->background);
  const glm::ivec3 o = v->origin;
  for (auto it = grid->cbeginValueOn(); it; ++it) {
    float x = *it;
    if (!std::isfinite(x))
      throw SceneError(path, "grid '" + grid->getName() + "' holds a value that is not finite (NaN or Inf)");
    if (it.isVoxelValue()) {
      const openvdb::Coord c = it.getCoord();
      v->values[v->index(c.x() - o.x, c.y() - o.y, c.z() - o.z)] = x;
    } else {  // an active tile: fill its box
      openvdb::CoordBBox tb;
      it.getBoundingBox(tb);
      tb.intersect(box);
      for (int k = tb.min().z(); k <= tb.max().z(); ++k)
        for (int j = tb.min().y(); j <= tb.max().y(); ++j)
          for (int i = tb.min().x(); i <= tb.max().x(); ++i) v->values[v->index(i - o.x, j - o.y, k - o.z)] = x;
    }
  }
  check_volume_samples(path, *v);
  finish_volume(*v);
  v->native = std::shared_ptr<const void>(openvdb::FloatGrid::ConstPtr(grid));
  return v;
}

IsoSurface extract_isosurfaces(const VolumeData& volume, const std::vector<float>& isovalues, float adaptivity,
                               int downsample) {
  const openvdb::FloatGrid::ConstPtr grid = downsample > 1 ? downsampled_grid(volume, downsample) : native_grid(volume);
  IsoSurface s;
  for (float isovalue : isovalues) {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> tris;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*grid, points, tris, quads, double(isovalue), double(adaptivity));
    const uint32_t base = uint32_t(s.positions.size());
    for (const openvdb::Vec3s& p : points) s.positions.emplace_back(p.x(), p.y(), p.z());
    // volumeToMesh orients faces for level sets (inside < isovalue); a density is inside
    // where it is above, so the winding is flipped to point the normals out of the material.
    const glm::uvec3 b(base);
    for (const openvdb::Vec3I& t : tris) s.triangles.push_back(glm::uvec3(t.x(), t.z(), t.y()) + b);
    for (const openvdb::Vec4I& q : quads) {
      s.triangles.push_back(glm::uvec3(q[0], q[2], q[1]) + b);
      s.triangles.push_back(glm::uvec3(q[0], q[3], q[2]) + b);
    }
  }
  return s;
}

}  // namespace hardline
