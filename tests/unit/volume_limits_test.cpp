// Hostile .vdb files (issue #25): coordinates at the edges of int32, whose 32-bit extents
// wrapped and let the dense copy write past its buffer, and boxes past the voxel limit,
// refused before the dense samples are allocated.
#include <algorithm>
#include <climits>
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include "scene/load_scene.h"
#include "scene/volume.h"
#include "test_support.h"

namespace hardline {
namespace {

using ::testing::HasSubstr;

// A float grid "density" with the value 1 at each of `voxels`.
void write_vdb(const std::string& path, std::initializer_list<openvdb::Coord> voxels) {
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->setName("density");
  auto acc = grid->getAccessor();
  for (const openvdb::Coord& c : voxels) acc.setValueOn(c, 1.0f);
  openvdb::io::File(path).write({grid});
}

std::string load_error(const std::string& path, const LoadOptions& options = {}) {
  try {
    load_scene(path, options);
  } catch (const SceneError& e) {
    return e.what();
  }
  ADD_FAILURE() << path << " loaded";
  return "";
}

TEST(HostileVdb, VoxelsAtTheEdgesOfInt32AreRefusedNotWrittenPastTheBuffer) {
  test::ScratchDir dir("vdb_edges");
  write_vdb(dir.file("edges.vdb"), {openvdb::Coord(INT_MIN, 0, 0), openvdb::Coord(INT_MAX - 1, 0, 0)});
  EXPECT_THAT(load_error(dir.file("edges.vdb")), HasSubstr("edge of the index space"));
  write_vdb(dir.file("low.vdb"), {openvdb::Coord(0, INT_MIN, 0)});  // its apron would lie below INT_MIN
  EXPECT_THAT(load_error(dir.file("low.vdb")), HasSubstr("edge of the index space"));
}

TEST(HostileVdb, TwoFarApartVoxelsAreRefusedBeforeTheDenseBoxIsAllocated) {
  test::ScratchDir dir("vdb_far");
  write_vdb(dir.file("far.vdb"), {openvdb::Coord(0, 0, 0), openvdb::Coord(1 << 30, 1 << 30, 1 << 30)});
  const std::string msg = load_error(dir.file("far.vdb"));
  EXPECT_THAT(msg, HasSubstr("over the limit of"));
  EXPECT_THAT(msg, HasSubstr("--max-voxels"));
}

TEST(HostileVdb, TheVoxelLimitIsTheCallersAndABoxWithinItLoads) {
  test::ScratchDir dir("vdb_limit");
  write_vdb(dir.file("box.vdb"), {openvdb::Coord(0, 0, 0), openvdb::Coord(9, 9, 9)});  // 12^3 with the apron
  LoadOptions small;
  small.max_voxels = 12 * 12 * 12 - 1;
  EXPECT_THAT(load_error(dir.file("box.vdb"), small), HasSubstr("over the limit of 1727 voxels"));
  small.max_voxels = 12 * 12 * 12;
  const SceneData data = load_scene(dir.file("box.vdb"), small);
  ASSERT_TRUE(data.volume);
  EXPECT_EQ(data.volume->dims, glm::ivec3(12));
  EXPECT_EQ(data.volume->active_voxels, 2u);
}

// Every cut of a good file is refused, none read past its end: OpenVDB's readers loop over
// counts from the file without checking the stream (tests/fuzz/corpus/vdb/regress-root-
// tiles-hang.vdb never returned), so the loader's stream throws when the file runs out.
TEST(HostileVdb, EveryTruncationOfAGoodFileIsRefused) {
  test::ScratchDir dir("vdb_cut");
  write_vdb(dir.file("box.vdb"), {openvdb::Coord(0, 0, 0), openvdb::Coord(9, 9, 9)});
  std::ifstream in(dir.file("box.vdb"), std::ios::binary);
  const std::string whole((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_TRUE(load_scene(dir.file("box.vdb")).volume);
  for (size_t cut = 0; cut < whole.size(); cut += std::max<size_t>(1, whole.size() / 97)) {
    test::write_text(dir.file("cut.vdb"), whole.substr(0, cut));
    EXPECT_FALSE(load_error(dir.file("cut.vdb")).empty()) << cut;
  }
}

// A fuzzer's find (tests/fuzz/corpus/vdb/regress-histogram-int-of-inf.vdb): values so large
// that the range overflowed, and the transfer function's lookup indexed with NaN.
TEST(HostileVdb, ValuesBeyondTheNormalisableRangeAreRefused) {
  test::ScratchDir dir("vdb_huge");
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->setName("density");
  grid->getAccessor().setValueOn(openvdb::Coord(0, 0, 0), -3e38f);
  grid->getAccessor().setValueOn(openvdb::Coord(1, 0, 0), 3e38f);
  openvdb::io::File(dir.file("huge.vdb")).write({grid});
  EXPECT_THAT(load_error(dir.file("huge.vdb")), HasSubstr("beyond +/-1e30"));
}

TEST(HostileVdb, ARangeTooNarrowToNormaliseIsWidened) {
  VolumeData v;
  v.dims = glm::ivec3(2, 1, 1);
  v.values = {1e-44f, 2e-44f};
  finish_volume(v, false);
  EXPECT_TRUE(std::isfinite(1.0f / (v.tf_hi - v.tf_lo)));
  EXPECT_TRUE(std::isfinite(v.normalized(2e-44f)));
}

}  // namespace
}  // namespace hardline
