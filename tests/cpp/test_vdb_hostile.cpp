// Hostile VDB files (issue 10, item 4): crafted files of a few kilobytes made OpenVDB allocate
// 3.4 to 11 GB and take up to 68 s, and a cut real file escaped as MemoryError. Every file here
// is a real VDB written by sinew, then cut or corrupted; each must end in a FileError, quickly,
// in a process limited to 2 GiB.
#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>


using namespace sinew;
using namespace sinew::test;

namespace {


// A small real VDB: two float grids (one sparse, one with many leaves) and metadata.
std::string real_vdb(const std::string& dir) {
  Volume a({40, 30, 20}, 0.0f);
  for (std::size_t i = 0; i < a.values.size(); ++i) a.values[i] = (i % 7 == 0) ? float(i % 100) : 0.0f;
  Volume b({6, 5, 4}, -1024.0f);
  b.values[b.index(1, 2, 3)] = 40.0f;
  b.values[b.index(5, 4, 0)] = 700.0f;
  write_vdb(dir + "/real.vdb", {{"muscle", &a, 0.0f, GridKind::Fog}, {"ct", &b, -1024.0f}},
            {{"source", "test"}});
  return slurp(dir + "/real.vdb");
}

using Make = std::function<std::string(std::size_t)>;

// Reads make(0) .. make(count - 1) in a child limited to 2 GiB of address space; each must end
// in a FileError (or read, where `may_read`), within 2 s.
[[noreturn]] void read_all_in_child(std::size_t count, const Make& make, const std::string& dir,
                                    bool may_read) {
  limit_address_space(std::size_t(2) << 30);
  int failures = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const std::string path = dir + "/x.vdb";
    std::filesystem::remove(path);  // a new file: ext4 flushes a file truncated and rewritten on close
    write_bytes(path, make(i));
    const auto t0 = std::chrono::steady_clock::now();
    for (const char* grid : {"muscle", "ct"}) {  // both grids' data
      try {
        read_vdb(path, grid);
        if (!may_read) {
          std::fprintf(stderr, "input %zu accepted\n", i);
          ++failures;
        }
      } catch (const FileError&) {
      } catch (const std::exception& e) {
        std::fprintf(stderr, "input %zu: not a FileError: %s\n", i, e.what());
        ++failures;
      }
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (secs > 2) {
      std::fprintf(stderr, "input %zu took %.1f s\n", i, secs);
      ++failures;
    }
  }
  std::fprintf(stderr, "%d failures\n", failures);
  std::exit(failures == 0 ? 0 : 1);
}

void expect_all_refused(std::size_t count, const Make& make, const std::string& dir, bool may_read) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(read_all_in_child(count, make, dir, may_read), ::testing::ExitedWithCode(0), "0 failures");
}

std::string u32(std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); }

}  // namespace

TEST(HostileVdb, CutFilesEndInFileErrors) {
  const auto dir = scratch_dir();
  const std::string real = real_vdb(dir);
  ASSERT_GT(real.size(), 20000u);
  EXPECT_EQ(read_vdb(dir + "/real.vdb", "ct").dims, (std::array<std::int64_t, 3>{5, 3, 4}));
  std::vector<std::size_t> cuts;
  for (std::size_t n = 0; n < real.size(); n += n < 800 ? 1 : 31) cuts.push_back(n);
  expect_all_refused(
      cuts.size(), [&](std::size_t i) { return real.substr(0, cuts[i]); }, dir, false);
}

TEST(HostileVdb, CorruptLengthsAndCountsEndInFileErrors) {
  const auto dir = scratch_dir();
  const std::string real = real_vdb(dir);
  // (tests/fuzz and the longer runs of docs/reliability.md try many more.)
  const std::uint64_t values[] = {0xffffffffull, 0x7fffffffffffffffull, 0x0000010000000000ull};
  const std::size_t n_values = sizeof values / sizeof values[0];
  std::vector<std::size_t> offsets;
  for (std::size_t o = 0; o + 8 <= real.size(); o += o < 400 ? 1 : 61) offsets.push_back(o);
  expect_all_refused(
      offsets.size() * n_values,
      [&](std::size_t i) {
        std::string b = real;
        const std::uint64_t v = values[i % n_values];
        std::memcpy(&b[offsets[i / n_values]], &v, v >> 32 ? 8 : 4);
        return b;
      },
      dir, /*may_read=*/true);  // a changed voxel value or UUID digit still reads
}

TEST(HostileVdb, CraftedLengthsNameTheProblem) {
  const auto dir = scratch_dir();
  const std::string real = real_vdb(dir);
  auto expect = [&](std::string bytes, const std::string& words) {
    write_bytes(dir + "/c.vdb", bytes);
    const auto t0 = std::chrono::steady_clock::now();
    try {
      read_vdb(dir + "/c.vdb", "ct");
      ADD_FAILURE() << "accepted; wanted " << words;
    } catch (const FileError& e) {
      EXPECT_NE(std::string(e.what()).find(dir + "/c.vdb"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos)
          << "wanted '" << words << "' in " << e.what();
    }
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  };
  // The grid name's length.
  const std::size_t name = real.find(u32(2) + "ct");
  ASSERT_NE(name, std::string::npos);
  std::string b = real;
  b.replace(name, 4, u32(0xfffffff0u));
  expect(b, "grid name claims 4294967280 bytes");
  // A metadata string's length.
  const std::size_t source = real.find(u32(6) + "source");
  ASSERT_NE(source, std::string::npos);
  b = real;
  b.replace(source, 4, u32(0x7fffffffu));
  expect(b, "file metadata name claims 2147483647 bytes");
  // The file cut in the middle of the second grid.
  expect(real.substr(0, real.size() - 100), "do not fit the file");
  // Not a VDB, and the oldest format versions.
  expect("this is not a vdb file at all", "not a VDB file");
  b = real;
  b.replace(8, 4, u32(211));
  expect(b, "format version 211 is older");
  b = real;
  b.replace(8, 4, u32(300));
  expect(b, "format version 300 is newer");
}

// Wrong types and a missing grid keep their clear messages.
TEST(HostileVdb, NonFloatAndMissingGrids) {
  const auto dir = scratch_dir();
  real_vdb(dir);
  try {
    read_vdb(dir + "/real.vdb", "nope");
    ADD_FAILURE();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("has no grid named 'nope'"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_vdb(dir + "/real.vdb").dims, (std::array<std::int64_t, 3>{5, 3, 4}));  // "ct" sorts first
}

// The check must pass every valid file: OpenVDB's own writer with each compression, half
// floats, tiles, inactive values of several kinds, instances and metadata of every type.
TEST(HostileVdb, ValidFilesOfEveryKindStillRead) {
  const auto dir = scratch_dir();
  openvdb::initialize();
  using openvdb::Coord;
  auto make = [](float background) {
    auto g = openvdb::FloatGrid::create(background);
    auto acc = g->getAccessor();
    for (int i = -40; i < 60; i += 3)
      for (int j = -20; j < 30; j += 5)
        for (int k = 0; k < 40; k += 7) acc.setValue(Coord(i, j, k), float(i * 7 + j - k));
    acc.setValueOff(Coord(1, 1, 1), -background);  // inactive values that are not the background
    acc.setValueOff(Coord(2, 1, 1), 3.5f);
    g->tree().fill(openvdb::CoordBBox(Coord(128, 0, 0), Coord(255, 127, 127)), 9.0f, true);  // an active tile
    g->transform().preScale(0.5);
    return g;
  };
  const std::uint32_t compressions[] = {openvdb::io::COMPRESS_NONE,
                                        openvdb::io::COMPRESS_ZIP,
                                        openvdb::io::COMPRESS_BLOSC,
                                        openvdb::io::COMPRESS_ACTIVE_MASK,
                                        openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK,
                                        openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK};
  int files = 0;
  for (std::uint32_t compression : compressions)
    for (bool half : {false, true}) {
      auto a = make(half ? 0.0f : 2.0f);
      a->setName("a");
      a->setSaveFloatAsHalf(half);
      a->insertMeta("i", openvdb::Int32Metadata(7));
      a->insertMeta("b", openvdb::BoolMetadata(true));
      a->insertMeta("v", openvdb::Vec3DMetadata(openvdb::Vec3d(1, 2, 3)));
      a->insertMeta("m", openvdb::Mat4DMetadata(openvdb::Mat4d::identity()));
      a->insertMeta("s", openvdb::StringMetadata("text"));
      auto instance = a->copyGrid();  // shares the tree: written as an instance
      instance->setName("instance");
      auto other = openvdb::Int32Grid::create(0);
      other->tree().setValue(Coord(1, 2, 3), 5);
      other->setName("labels");
      const std::string path = dir + "/v" + std::to_string(files++) + ".vdb";
      openvdb::io::File file(path);
      file.setCompression(compression);
      openvdb::MetaMap meta;
      meta.insertMeta("f", openvdb::FloatMetadata(1.5f));
      meta.insertMeta("l", openvdb::Int64Metadata(1ll << 40));
      file.write({a, instance, other}, meta);
      file.close();
      for (const std::string name : {"a", "instance"}) {
        Volume v;
        try {
          v = read_vdb(path, name);
        } catch (const std::exception& e) {
          FAIL() << e.what() << " compression " << compression << " half " << half;
        }
        // Compare with OpenVDB's own reading.
        openvdb::io::File in(path);
        in.open();
        auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(in.readGrid(name));
        const auto box = g->evalActiveVoxelBoundingBox();
        ASSERT_EQ(v.dims, (std::array<std::int64_t, 3>{box.dim().x(), box.dim().y(), box.dim().z()}));
        auto acc = g->getConstAccessor();
        for (int k = 0; k < 40; k += 3)
          for (int j = 0; j < v.dims[1]; j += 7)
            for (int i = 0; i < v.dims[0]; i += 5)
              ASSERT_EQ(v.at(i, j, k), acc.getValue(box.min() + Coord(i, j, k))) << path << " " << name;
      }
      // An Int32 grid (a label grid) named explicitly is read as float ids, through the same checks.
      const Volume ids = read_vdb(path, "labels");
      ASSERT_EQ(ids.dims, (std::array<std::int64_t, 3>{1, 1, 1}));
      EXPECT_EQ(ids.at(0, 0, 0), 5.0f);
    }
}

// A real CT through sinew's writer and reader is unchanged.
TEST(HostileVdb, RealCtRoundTrips) {
  const auto dir = scratch_dir();
  const Volume ct = read_volume(shared_data("vtk_headsq/quarter.nhdr"));
  write_vdb(dir + "/ct.vdb", {{"ct", &ct, -1.0f}});
  const Volume back = read_vdb(dir + "/ct.vdb");
  ASSERT_EQ(back.dims, ct.dims);
  EXPECT_TRUE(back.values == ct.values);
}
