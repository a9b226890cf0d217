// Writes the tiny .vdb seeds of the vdb fuzzer into the folder given (tests/fuzz/make_corpus.py
// runs it from the fuzz build): each a few voxels inside one leaf node, written with the
// active-mask compression (inactive tiles as one byte), so the files stay a few KB and the
// fuzzer mutates small inputs that reach every branch of load_vdb.
#include <cmath>
#include <cstdio>
#include <string>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

namespace {

void write(const std::string& path, const openvdb::GridPtrVec& grids, uint32_t compression) {
  openvdb::io::File file(path);
  file.setCompression(compression);
  file.write(grids);
  file.close();
  std::printf("%s\n", path.c_str());
}

openvdb::FloatGrid::Ptr ball(const std::string& name, float radius) {
  auto grid = openvdb::FloatGrid::create(0.0f);
  grid->setName(name);
  auto acc = grid->getAccessor();
  // Centred in the leaf [0, 8)^3, so the tree has one leaf.
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) {
        const float x = float(i) - 3.5f, y = float(j) - 3.5f, z = float(k) - 3.5f;
        const float d = radius - std::sqrt(x * x + y * y + z * z);
        if (d > 0) acc.setValue(openvdb::Coord(i, j, k), d);
      }
  return grid;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  openvdb::initialize();

  // A density ball, with the active mask alone and with zip as well.
  write(dir + "/ball-none.vdb", {ball("density", 2.5f)}, openvdb::io::COMPRESS_ACTIVE_MASK);
  write(dir + "/ball-zip.vdb", {ball("density", 2.5f)}, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);

  // Two float grids, "density" second (the loader picks it), one scaled and translated.
  {
    auto other = ball("temperature", 1.5f);
    auto density = ball("density", 1.5f);
    density->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    density->transform().postTranslate(openvdb::Vec3d(1, 2, 3));
    write(dir + "/two-grids.vdb", {other, density}, openvdb::io::COMPRESS_ACTIVE_MASK);
  }

  // An active tile (a whole 8^3 leaf as one value) beside one voxel.
  {
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->tree().addTile(1, openvdb::Coord(0, 0, 0), 1.0f, true);
    grid->tree().setValue(openvdb::Coord(9, 0, 0), 0.5f);
    write(dir + "/tile.vdb", {grid}, openvdb::io::COMPRESS_ACTIVE_MASK);
  }

  // No float grid: a vector grid only (refused).
  {
    auto grid = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
    grid->setName("velocity");
    grid->tree().setValue(openvdb::Coord(0, 0, 0), openvdb::Vec3s(1, 0, 0));
    write(dir + "/vector-only.vdb", {grid}, openvdb::io::COMPRESS_ACTIVE_MASK);
  }

  // An empty float grid (refused: nothing to render).
  {
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    write(dir + "/empty.vdb", {grid}, openvdb::io::COMPRESS_NONE);
  }
  return 0;
}
