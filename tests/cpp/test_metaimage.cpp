#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

using namespace sinew;
using namespace sinew::test;

namespace {

// 4x3x2 samples (`extra` fields override the others); axis 0 points along +y and axis 1 along -x (a 90 degree turn about z).
std::string header(const std::string& type, bool big, const std::string& data_file,
                   const std::string& extra = "") {
  return "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = " +
         std::string(big ? "True" : "False") + "\n" +
         "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 10 -20 30\nCenterOfRotation = 0 0 0\n"
         "AnatomicalOrientation = RAI\nElementSpacing = 0.5 0.75 2\nDimSize = 4 3 2\n" + extra +
         "ElementType = " + type + "\nElementDataFile = " + data_file + "\n";
}

template <typename T>
void check_type(const std::string& type, double offset) {
  const auto dir = scratch_dir();
  for (bool big : {false, true}) {
    const std::string data = encode<T>(24, offset, big);
    const std::string zdata = deflate_bytes(data, false);
    const std::string tag = type + (big ? "_b" : "_l");
    write_bytes(dir + "/" + tag + ".raw", data);
    write_bytes(dir + "/" + tag + ".zraw", zdata);
    write_bytes(dir + "/" + tag + ".mhd", header(type, big, tag + ".raw"));
    write_bytes(dir + "/" + tag + "_z.mhd", header(type, big, tag + ".zraw",
        "CompressedData = True\nCompressedDataSize = " + std::to_string(zdata.size()) + "\n"));
    write_bytes(dir + "/" + tag + ".mha", header(type, big, "LOCAL") + data);
    write_bytes(dir + "/" + tag + "_z.mha", header(type, big, "LOCAL", "CompressedData = True\n") + zdata);
    for (const std::string& name : {tag + ".mhd", tag + "_z.mhd", tag + ".mha", tag + "_z.mha"}) {
      Volume v = read_volume(dir + "/" + name);
      ASSERT_EQ(v.dims, (std::array<std::int64_t, 3>{4, 3, 2})) << name;
      for (std::size_t i = 0; i < 24; ++i)
        ASSERT_FLOAT_EQ(v.values[i], static_cast<float>(static_cast<T>(offset + double(i)))) << name << " at " << i;
      Eigen::Matrix4d A;
      A << 0, -0.75, 0, 10,  0.5, 0, 0, -20,  0, 0, 2, 30,  0, 0, 0, 1;
      EXPECT_TRUE(v.index_to_world.isApprox(A)) << name << "\n" << v.index_to_world;
      EXPECT_EQ(v.units, "");
    }
  }
}

}  // namespace

TEST(MetaImage, EveryTypeByteOrderAndStorage) {
  check_type<std::int8_t>("MET_CHAR", -12);
  check_type<std::uint8_t>("MET_UCHAR", 200);
  check_type<std::int16_t>("MET_SHORT", -1024);
  check_type<std::uint16_t>("MET_USHORT", 60000);
  check_type<std::int32_t>("MET_INT", -100000);
  check_type<std::uint32_t>("MET_UINT", 3000000000.0);
  check_type<std::int32_t>("MET_LONG", -7);  // MetaIO's long is 4 bytes
  check_type<std::uint32_t>("MET_ULONG", 4000000000.0);
  check_type<std::int64_t>("MET_LONG_LONG", -5);
  check_type<std::uint64_t>("MET_ULONG_LONG", 7);
  check_type<float>("MET_FLOAT", -0.25);
  check_type<double>("MET_DOUBLE", 1e6);
}

TEST(MetaImage, SynonymsHeaderSizeAndModality) {
  const auto dir = scratch_dir();
  const std::string data = encode<std::int16_t>(24, -1000, false);
  const std::string head = "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementSize = 1 2 3\n"
                           "Position = 1 2 3\nOrientation = 1 0 0 0 1 0 0 0 1\nModality = MET_MOD_CT\n"
                           "ElementByteOrderMSB = False\nElementType = MET_SHORT\n";
  write_bytes(dir + "/skip.raw", std::string(100, 'h') + data);
  write_bytes(dir + "/skip.mhd", head + "HeaderSize = 100\nElementDataFile = skip.raw\n");
  write_bytes(dir + "/tail.mhd", head + "HeaderSize = -1\nElementDataFile = skip.raw\n");
  for (const char* name : {"/skip.mhd", "/tail.mhd"}) {
    Volume v = read_metaimage(dir + name);
    EXPECT_EQ(v.values[0], -1000.0f);
    EXPECT_EQ(v.values[23], -977.0f);
    EXPECT_EQ(v.spacing(), Eigen::Vector3d(1, 2, 3));
    EXPECT_EQ(v.origin(), Eigen::Vector3d(1, 2, 3));
    EXPECT_EQ(v.units, "HU");
    EXPECT_EQ(v.original_type, ValueType::Int16);
  }
  // A 2D image is one slice; Origin is the third synonym of Offset.
  write_bytes(dir + "/flat.mha", "NDims = 2\nDimSize = 3 2\nOrigin = 5 6\nElementSpacing = 0.5 0.5\n"
                                 "ElementType = MET_UCHAR\nElementDataFile = LOCAL\n" + std::string("abcdef"));
  Volume f = read_metaimage(dir + "/flat.mha");
  EXPECT_EQ(f.dims, (std::array<std::int64_t, 3>{3, 2, 1}));
  EXPECT_EQ(f.values[5], float('f'));
  EXPECT_EQ(f.origin(), Eigen::Vector3d(5, 6, 0));
}

TEST(MetaImage, BadInputNamesTheFileAndTheProblem) {
  const auto dir = scratch_dir();
  const std::string data = encode<std::int16_t>(24, 0, false);
  const std::string zdata = deflate_bytes(data, false);
  auto check = [&](const std::string& name, const std::string& content, const std::string& words,
                   const std::string& blamed = "") {
    write_bytes(dir + "/" + name, content);
    expect_file_error(read_metaimage, dir + "/" + name, words, blamed.empty() ? "" : dir + "/" + blamed);
  };
  check("trunc.mha", header("MET_SHORT", false, "LOCAL") + data.substr(0, 40), "truncated");
  check("long.mha", header("MET_SHORT", false, "LOCAL") + data + "x", "disagrees");
  check("ztrunc.mha", header("MET_SHORT", false, "LOCAL", "CompressedData = True\n") + zdata.substr(0, 10),
        "compressed data");
  check("zsize.mha", header("MET_SHORT", false, "LOCAL", "CompressedData = True\nCompressedDataSize = 9999\n") + zdata,
        "CompressedDataSize");
  check("bomb.mha", "NDims = 3\nDimSize = 1000 1000 1000\nElementType = MET_SHORT\nCompressedData = True\n"
        "ElementDataFile = LOCAL\n" + zdata, "cannot hold");
  check("missing.mhd", header("MET_SHORT", false, "nowhere.raw"), "not found");
  check("type.mha", header("MET_FLOAT_ARRAY", false, "LOCAL") + data, "unsupported MetaImage ElementType");
  check("rgb.mha", header("MET_SHORT", false, "LOCAL", "ElementNumberOfChannels = 3\n") + data, "single-channel");
  check("ascii.mha", header("MET_SHORT", false, "LOCAL", "BinaryData = False\n") + "1 2 3", "ASCII");
  check("list.mhd", header("MET_SHORT", false, "LIST"), "not supported");
  check("huge.mha", "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
        "exceed the limit");
  check("zero.mha", "NDims = 3\nDimSize = 4 0 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n", "positive");
  check("ndims.mha", "NDims = 4\nDimSize = 1 1 1 1\nElementType = MET_SHORT\nElementDataFile = LOCAL\n", "NDims");
  check("dimsize.mha", "NDims = 3\nDimSize = 4 3\nElementType = MET_SHORT\nElementDataFile = LOCAL\n", "DimSize");
  check("nodata.mhd", "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n", "ElementDataFile");
  check("matrix.mha", header("MET_SHORT", false, "LOCAL", "TransformMatrix = 1 0 0 1 0 0 0 0 1\n") + data,
        "degenerate");
  check("flag.mha", header("MET_SHORT", false, "LOCAL", "CompressedData = maybe\n") + data, "True or False");
  // The detached data file is named when it is the one at fault.
  write_bytes(dir + "/short.raw", data.substr(0, 8));
  check("short.mhd", header("MET_SHORT", false, "short.raw"), "truncated", "short.raw");
  check("tail.mhd", header("MET_SHORT", false, "short.raw", "HeaderSize = -1\n"), "truncated", "short.raw");
  EXPECT_THROW(read_metaimage(dir + "/absent.mhd"), FileError);
}
