// Hostile .vdb files (issue #25): coordinates at the edges of int32, whose 32-bit extents
// wrapped and let the dense copy write past its buffer, and boxes past the voxel limit,
// refused before the dense samples are allocated.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include "scene/load_scene.h"
#include "scene/volume.h"
#include "scene/volume_reader.h"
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
  SCOPED_TRACE(path);
  return test::scene_error([&] { load_scene(path, options); });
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

// The server reads .vdb files in a process of its own (volume_reader.h).
VolumeReaderOptions reader(size_t max_voxels = size_t(1) << 28) {
  VolumeReaderOptions o;
  o.program = HARDLINE_VDB_READER;
  o.max_voxels = max_voxels;
  return o;
}

std::string isolated_error(const std::string& path, const VolumeReaderOptions& o) {
  SCOPED_TRACE(path);
  return test::scene_error([&] { load_vdb_isolated(path, o); });
}

TEST(VolumeReader, AFileReadApartGivesTheSamplesOfOneReadHere) {
  test::ScratchDir dir("vdb_apart");
  openvdb::initialize();
  auto grid = openvdb::FloatGrid::create(-0.5f);
  grid->setName("density");
  grid->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
  grid->transform().postTranslate(openvdb::Vec3d(1.0, -2.0, 3.0));
  auto acc = grid->getAccessor();
  for (int i = 0; i < 7; ++i) acc.setValueOn(openvdb::Coord(i - 3, 2 * i, -i), float(i) * 0.75f);
  grid->tree().addTile(1, openvdb::Coord(64, 64, 64), 2.0f, true);  // an active 8^3 tile
  openvdb::io::File(dir.file("v.vdb")).write({grid});

  const std::shared_ptr<const VolumeData> here = load_vdb(dir.file("v.vdb"));
  const std::shared_ptr<const VolumeData> apart = load_vdb_isolated(dir.file("v.vdb"), reader());
  EXPECT_EQ(apart->name, here->name);
  EXPECT_EQ(apart->origin, here->origin);
  EXPECT_EQ(apart->dims, here->dims);
  EXPECT_EQ(apart->background, here->background);
  EXPECT_EQ(apart->linear, here->linear);
  EXPECT_EQ(apart->translation, here->translation);
  EXPECT_TRUE(apart->values == here->values);
  EXPECT_EQ(apart->active_voxels, here->active_voxels);
  EXPECT_EQ(apart->histogram, here->histogram);
  EXPECT_EQ(apart->brick_max, here->brick_max);
  // And through load_scene, as the server and `hardline render` call it.
  LoadOptions o;
  o.volume_reader = HARDLINE_VDB_READER;
  EXPECT_TRUE(load_scene(dir.file("v.vdb"), o).volume->values == here->values);
}

TEST(VolumeReader, WhatTheReaderRefusesComesBackWithItsReason) {
  test::ScratchDir dir("vdb_apart_refused");
  write_vdb(dir.file("far.vdb"), {openvdb::Coord(0, 0, 0), openvdb::Coord(1 << 30, 1 << 30, 1 << 30)});
  EXPECT_THAT(isolated_error(dir.file("far.vdb"), reader()), HasSubstr("over the limit of"));
  write_vdb(dir.file("box.vdb"), {openvdb::Coord(0, 0, 0), openvdb::Coord(9, 9, 9)});
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), reader(12 * 12 * 12 - 1)), HasSubstr("over the limit of 1727"));
  test::write_text(dir.file("text.vdb"), "not a volume");
  EXPECT_THAT(isolated_error(dir.file("text.vdb"), reader()), HasSubstr("cannot read the OpenVDB file"));
  // The fuzzer's finds that OpenVDB itself mishandles: a tree node leaked on a refused file,
  // and a metadata string of 4 GiB declared just before the end. Here they cost the reader.
  // (The two strings are no fuzzing seeds: under ASan an allocation that large is a report
  // whatever the code does with it; the reader's cap turns it into a refusal.)
  for (const char* name : {"fuzz/corpus/vdb/regress-truncated-read-leaks-node.vdb",
                           "unit/data/vdb/metadata-string-4gib-before-eof.vdb", "unit/data/vdb/metadata-string-oom.vdb"}) {
    const std::string path = std::string(HARDLINE_SOURCE_DIR) + "/tests/" + name;
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    EXPECT_FALSE(isolated_error(path, reader()).empty()) << name;
  }
}

TEST(VolumeReader, AReaderThatDiesLiesOrIsMissingIsRefused) {
  test::ScratchDir dir("vdb_liar");
  write_vdb(dir.file("box.vdb"), {openvdb::Coord(0, 0, 0)});
  VolumeReaderOptions o = reader();
  o.program = "/bin/false";
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("the volume reader failed (exit status 1)"));
  o.program = "/bin/echo";  // prints its arguments: no header
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("malformed answer"));
  test::write_text(dir.file("zeros.sh"), "#!/bin/sh\nprintf HLVOL001\nhead -c 200 /dev/zero\n");
  std::filesystem::permissions(dir.file("zeros.sh"), std::filesystem::perms::owner_all);
  o.program = dir.file("zeros.sh");  // the magic, then dimensions of 0
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("malformed answer"));
  test::write_text(dir.file("crash.sh"), "#!/bin/sh\nkill -SEGV $$\n");
  std::filesystem::permissions(dir.file("crash.sh"), std::filesystem::perms::owner_all);
  o.program = dir.file("crash.sh");
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("the volume reader died (signal 11)"));
  o.program = dir.file("missing");
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("cannot start the volume reader"));
}

TEST(VolumeReader, ACancelledOrSlowReaderIsKilled) {
  test::ScratchDir dir("vdb_slow");
  write_vdb(dir.file("box.vdb"), {openvdb::Coord(0, 0, 0)});
  test::write_text(dir.file("slow.sh"), "#!/bin/sh\nexec sleep 60\n");
  std::filesystem::permissions(dir.file("slow.sh"), std::filesystem::perms::owner_all);
  VolumeReaderOptions o = reader();
  o.program = dir.file("slow.sh");
  const std::atomic<bool> cancel{true};
  o.cancel = &cancel;
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("loading was cancelled"));
  o.cancel = nullptr;
  o.timeout_s = 0.2;
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("took longer than"));
}

// A reader that closes its pipes and sleeps is killed at the time-out like one that keeps them
// open; so is what it started (its process group), which may hold the pipes past its exit.
TEST(VolumeReader, AReaderThatHidesOrLeavesAChildBehindIsKilledWithIt) {
  test::ScratchDir dir("vdb_hide");
  write_vdb(dir.file("box.vdb"), {openvdb::Coord(0, 0, 0)});
  VolumeReaderOptions o = reader();
  o.timeout_s = 0.3;
  test::write_text(dir.file("hide.sh"), "#!/bin/sh\nexec >&- 2>&-\nexec sleep 60\n");
  std::filesystem::permissions(dir.file("hide.sh"), std::filesystem::perms::owner_all);
  o.program = dir.file("hide.sh");
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("took longer than"));
  test::write_text(dir.file("fork.sh"), "#!/bin/sh\nsleep 60 &\necho $! > " + dir.file("grandchild") + "\nexit 0\n");
  std::filesystem::permissions(dir.file("fork.sh"), std::filesystem::perms::owner_all);
  o.program = dir.file("fork.sh");
  EXPECT_THAT(isolated_error(dir.file("box.vdb"), o), HasSubstr("took longer than"));
  std::ifstream pid_file(dir.file("grandchild"));
  int pid = 0;
  ASSERT_TRUE(pid_file >> pid);
  // Gone, or a zombie until its new parent reaps it: not sleeping on.
  std::string state = "gone";
  for (int i = 0; i < 50; ++i) {
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string skip;
    if (!(stat >> skip >> skip >> state)) state = "gone";
    if (state == "gone" || state == "Z") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(state == "gone" || state == "Z") << "the reader's child is still " << state;
}

TEST(HostileVdb, ABackgroundPastTheNormalisableRangeIsRefused) {
  VolumeData v;
  v.name = "density";
  v.dims = glm::ivec3(2, 1, 1);
  v.values = {0.0f, 1.0f};
  v.background = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(check_volume_samples("x.vdb", v), SceneError);
  v.background = 3e38f;
  EXPECT_THROW(check_volume_samples("x.vdb", v), SceneError);
  v.background = 0.0f;
  EXPECT_NO_THROW(check_volume_samples("x.vdb", v));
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
