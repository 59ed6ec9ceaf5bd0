#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <openvdb/openvdb.h>

using namespace sinew;

TEST(Vdb, WriteReadKeepsValuesAffineAndMetadata) {
  const auto dir = sinew::test::scratch_dir();
  Volume v({6, 5, 4}, -1024.0f);
  v.values[v.index(1, 2, 3)] = 40.0f;
  v.values[v.index(5, 4, 0)] = 700.0f;
  v.index_to_world << 0.8, 0, 0, 121, 0, 0.8, 0, 198, 0, 0, 1.5, 150, 0, 0, 0, 1;
  write_vdb(dir + "/ct.vdb", {{"ct", &v, -1024.0f}}, {{"source", "unit-test"}});

  openvdb::initialize();
  openvdb::io::File f(dir + "/ct.vdb");
  f.open();
  EXPECT_EQ(f.getMetadata()->metaValue<std::string>("source"), "unit-test");
  auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("ct"));
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->activeVoxelCount(), 2u);  // air is the inactive background
  EXPECT_EQ(grid->tree().getValue(openvdb::Coord(1, 2, 3)), 40.0f);
  const auto w = grid->indexToWorld(openvdb::Vec3d(1, 2, 3));
  EXPECT_NEAR(w.x(), 121.8, 1e-9);
  EXPECT_NEAR(w.y(), 199.6, 1e-9);
  EXPECT_NEAR(w.z(), 154.5, 1e-9);
  f.close();

  Volume r = read_vdb(dir + "/ct.vdb", "ct");
  // Read back to the active bounding box: (1..5, 2..4, 0..3).
  EXPECT_EQ(r.dims, (std::array<std::int64_t, 3>{5, 3, 4}));
  EXPECT_EQ(r.at(0, 0, 3), 40.0f);
  EXPECT_EQ(r.at(4, 2, 0), 700.0f);
  const Eigen::Vector4d p = r.index_to_world * Eigen::Vector4d(0, 0, 3, 1);
  EXPECT_NEAR(p.x(), 121.8, 1e-9);
  EXPECT_NEAR(p.z(), 154.5, 1e-9);
}

TEST(Vdb, BadFilesRaiseFileErrors) {
  const auto dir = sinew::test::scratch_dir();
  sinew::test::write_bytes(dir + "/junk.vdb", "this is not a vdb file at all");
  EXPECT_THROW(read_vdb(dir + "/junk.vdb"), FileError);
  EXPECT_THROW(read_vdb(dir + "/none.vdb"), FileError);
  Volume v({2, 2, 2}, 1.0f);
  write_vdb(dir + "/a.vdb", {{"ct", &v, 0.0f}});
  EXPECT_THROW(read_vdb(dir + "/a.vdb", "nope"), FileError);
}

TEST(Vdb, GridKindsSetTypeAndClassAndTheWorldScaleTheTransform) {
  const auto dir = sinew::test::scratch_dir();
  Volume labels({4, 4, 4}, 0.0f), density({4, 4, 4}, 0.0f);
  labels.index_to_world(0, 3) = 100.0;
  density.index_to_world = labels.index_to_world;
  labels.values[labels.index(1, 2, 3)] = 2.9999f;  // ids held as floats are rounded
  density.values[density.index(1, 2, 3)] = 0.5f;
  write_vdb(dir + "/k.vdb", {{"label", &labels, 0.0f, GridKind::Label}, {"density", &density, 0.0f, GridKind::Fog},
                             {"ct", &density, 0.0f}}, {}, 0.001);
  openvdb::initialize();
  openvdb::io::File f(dir + "/k.vdb");
  f.open();
  auto label = openvdb::gridPtrCast<openvdb::Int32Grid>(f.readGrid("label"));
  ASSERT_TRUE(label);
  EXPECT_EQ(label->tree().getValue(openvdb::Coord(1, 2, 3)), 3);
  EXPECT_EQ(label->activeVoxelCount(), 1u);
  EXPECT_EQ(f.readGrid("density")->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(label->getGridClass(), openvdb::GRID_UNKNOWN);
  EXPECT_TRUE(f.readGrid("ct")->getMetadata<openvdb::StringMetadata>(openvdb::GridBase::META_GRID_CLASS));
  const auto w = label->indexToWorld(openvdb::Vec3d(1, 2, 3));  // metres
  EXPECT_NEAR(w.x(), 0.101, 1e-12);
  EXPECT_NEAR(w.z(), 0.003, 1e-12);
  f.close();
  // A named Int32 grid reads back as float ids.
  const Volume back = read_vdb(dir + "/k.vdb", "label");
  EXPECT_EQ(back.at(0, 0, 0), 3.0f);
  EXPECT_NEAR(back.index_to_world(0, 0), 0.001, 1e-15);
  EXPECT_THROW(write_vdb(dir + "/bad.vdb", {{"ct", &density, 0.0f}}, {}, 0.0), Error);
}
