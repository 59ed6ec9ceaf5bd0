#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <filesystem>

using namespace sinew;
using sinew::test::scratch_dir;
using sinew::test::shared_data;
using sinew::test::encode;
using sinew::test::write_bytes;

namespace {

std::string gzip(const std::string& data) { return sinew::test::deflate_bytes(data, true); }

std::string header(const std::string& type, const std::string& encoding, const std::string& endian,
                   const std::string& extra = "") {
  return "NRRD0004\ntype: " + type + "\ndimension: 3\nsizes: 4 3 2\nspace: left-posterior-superior\n"
         "space directions: (0.5,0,0) (0,0.75,0) (0,0,2)\nspace origin: (10,-20,30)\n"
         "endian: " + endian + "\nencoding: " + encoding + "\n" + extra;
}

template <typename T>
void check_type(const std::string& type, double offset) {
  const auto dir = scratch_dir();
  for (bool big : {false, true}) {
    for (std::string enc : {"raw", "gzip"}) {
      const std::string data = encode<T>(24, offset, big);
      const std::string path = dir + "/v_" + type + enc + (big ? "b" : "l") + ".nrrd";
      write_bytes(path, header(type, enc, big ? "big" : "little") + "\n" + (enc == "gzip" ? gzip(data) : data));
      Volume v = read_nrrd(path);
      ASSERT_EQ(v.dims[0], 4);
      ASSERT_EQ(v.dims[1], 3);
      ASSERT_EQ(v.dims[2], 2);
      for (std::size_t i = 0; i < 24; ++i)
        ASSERT_FLOAT_EQ(v.values[i], static_cast<float>(static_cast<T>(offset + double(i))))
            << type << " " << enc << " big=" << big << " at " << i;
      EXPECT_DOUBLE_EQ(v.index_to_world(0, 0), 0.5);
      EXPECT_DOUBLE_EQ(v.index_to_world(1, 1), 0.75);
      EXPECT_DOUBLE_EQ(v.index_to_world(2, 2), 2.0);
      EXPECT_DOUBLE_EQ(v.index_to_world(1, 3), -20.0);
    }
  }
}

}  // namespace

TEST(Nrrd, EveryTypeEncodingAndByteOrder) {
  check_type<std::int8_t>("int8", -12);
  check_type<std::uint8_t>("uchar", 200);
  check_type<std::int16_t>("short", -1024);
  check_type<std::uint16_t>("unsigned short", 60000);
  check_type<std::int32_t>("int", -100000);
  check_type<std::uint32_t>("uint32", 3000000000.0);
  check_type<std::int64_t>("int64", -5);
  check_type<std::uint64_t>("ulonglong", 7);
  check_type<float>("float", -0.25);
  check_type<double>("double", 1e6);
}

TEST(Nrrd, DetachedSliceListAndAscii) {
  const auto dir = scratch_dir();
  const std::string all = encode<std::int16_t>(24, 100, false);
  for (int k = 0; k < 2; ++k) write_bytes(dir + "/s." + std::to_string(k + 1), all.substr(k * 24, 24));
  write_bytes(dir + "/list.nhdr", header("short", "raw", "little", "data file: s.%d 1 2 1\n"));
  Volume v = read_nrrd(dir + "/list.nhdr");
  for (int i = 0; i < 24; ++i) ASSERT_EQ(v.values[i], 100 + i);

  std::string text;
  for (int i = 0; i < 24; ++i) text += std::to_string(i * 3) + (i % 4 == 3 ? "\n" : " ");
  write_bytes(dir + "/a.nrrd", header("float", "ascii", "little") + "\n" + text);
  Volume a = read_nrrd(dir + "/a.nrrd");
  EXPECT_EQ(a.values[23], 69.0f);
}

TEST(Nrrd, BadInputNamesTheFileAndTheProblem) {
  const auto dir = scratch_dir();
  auto expect_error = [&](const std::string& name, const std::string& content, const std::string& words) {
    const std::string path = dir + "/" + name;
    write_bytes(path, content);
    try {
      read_nrrd(path);
      FAIL() << name << " was accepted";
    } catch (const FileError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  const std::string data = encode<std::int16_t>(24, 0, false);
  expect_error("truncated.nrrd", header("short", "raw", "little") + "\n" + data.substr(0, 30), "truncated");
  expect_error("long.nrrd", header("short", "raw", "little") + "\n" + data + "xx", "disagrees");
  expect_error("gz.nrrd", header("short", "gzip", "little") + "\n" + gzip(data).substr(0, 20), "compressed data");
  expect_error("type.nrrd", header("block", "raw", "little") + "\n" + data, "unsupported NRRD type");
  expect_error("enc.nrrd", header("short", "bzip2", "little") + "\n" + data, "unsupported NRRD encoding");
  expect_error("magic.nrrd", "P6\n4 3\n255\n", "not a NRRD file");
  expect_error("missing.nhdr", header("short", "raw", "little", "data file: nowhere.raw\n"), "not found");
  expect_error("huge.nrrd",
               "NRRD0004\ntype: short\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\n",
               "exceed the limit");
  expect_error("bomb.nrrd",
               "NRRD0004\ntype: short\ndimension: 3\nsizes: 1000 1000 1000\nencoding: gzip\n\n" + gzip(data),
               "cannot hold");
  expect_error("bigraw.nrrd",
               "NRRD0004\ntype: short\ndimension: 3\nsizes: 1000 1000 1000\nencoding: raw\n\n" + data,
               "truncated");
  expect_error("dims.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 0 2\nencoding: raw\n\n", "positive");
  expect_error("nosizes.nrrd", "NRRD0004\ntype: short\ndimension: 3\nencoding: raw\n\n", "'sizes'");
  EXPECT_THROW(read_nrrd(dir + "/absent.nrrd"), FileError);
}

TEST(Nrrd, RealLegCtMatchesItsSourceFacts) {
  Volume v = read_volume(shared_data("vhf_lower_limb/vhf_leg_right_1mm.nhdr"));
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{137, 170, 350}));
  EXPECT_EQ(v.spacing(), Eigen::Vector3d(1, 1, 1));
  EXPECT_EQ(v.origin(), Eigen::Vector3d(121, 198, 150));
  const auto r = v.value_range();
  EXPECT_EQ(r[0], -1024.0f);
  EXPECT_EQ(r[1], 1829.0f);
  EXPECT_EQ(v.units, "HU");
  EXPECT_EQ(v.original_type, ValueType::Int16);
}

TEST(Nrrd, BundledDemoEqualsTheSharedOriginal) {
  Volume demo = read_volume(std::string(SINEW_DEMO_DATA) + "/vhf_leg_right_1mm.nhdr");
  Volume orig = read_volume(shared_data("vhf_lower_limb/vhf_leg_right_1mm.nhdr"));
  ASSERT_EQ(demo.dims, orig.dims);
  EXPECT_TRUE(demo.values == orig.values);
  EXPECT_TRUE(demo.index_to_world.isApprox(orig.index_to_world));
}

TEST(Nrrd, VtkHeadsqSliceStack) {
  Volume v = read_volume(shared_data("vtk_headsq/quarter.nhdr"));
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{64, 64, 93}));
  EXPECT_NEAR(v.spacing()[0], 3.2, 1e-9);
  EXPECT_NEAR(v.spacing()[2], 1.5, 1e-9);
  EXPECT_EQ(v.value_range()[0], 0.0f);
  EXPECT_EQ(v.value_range()[1], 3926.0f);
}

TEST(Nrrd, WriteReadRoundTripIsAtomic) {
  const auto dir = scratch_dir();
  Volume v({5, 4, 3});
  for (std::size_t i = 0; i < v.values.size(); ++i) v.values[i] = float(i) * 0.5f - 7.0f;
  v.index_to_world(0, 1) = 0.3;  // oblique
  v.index_to_world(2, 3) = -44.5;
  write_nrrd(dir + "/out.nrrd", v);
  Volume r = read_nrrd(dir + "/out.nrrd");
  EXPECT_TRUE(r.values == v.values);
  EXPECT_TRUE(r.index_to_world.isApprox(v.index_to_world));
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().filename(), "out.nrrd") << "temp file left behind";
}
