#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <cmath>
#include <limits>

using namespace sinew;
using namespace sinew::test;

namespace {

// The fields of a NIfTI-1 header the reader uses; bytes() lays them out at their offsets.
struct NiftiHeader {
  std::int16_t dim[8] = {3, 4, 3, 2, 1, 1, 1, 1};
  std::int16_t datatype = 4, bitpix = 16;
  float pixdim[8] = {1, 0.5f, 0.75f, 2, 1, 1, 1, 1};
  float vox_offset = 352, scl_slope = 0, scl_inter = 0;
  char xyzt_units = 2;  // millimetres
  std::int16_t qform_code = 0, sform_code = 0;
  float quatern[3] = {0, 0, 0}, qoffset[3] = {0, 0, 0};
  float srow[3][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}};
  std::string magic = "n+1";
  std::int32_t sizeof_hdr = 348;

  std::string bytes(bool big) const {
    std::string h(348, '\0');
    poke(h, 0, sizeof_hdr, big);
    for (int i = 0; i < 8; ++i) poke(h, 40 + 2 * i, dim[i], big);
    poke(h, 70, datatype, big);
    poke(h, 72, bitpix, big);
    for (int i = 0; i < 8; ++i) poke(h, 76 + 4 * i, pixdim[i], big);
    poke(h, 108, vox_offset, big);
    poke(h, 112, scl_slope, big);
    poke(h, 116, scl_inter, big);
    h[123] = xyzt_units;
    poke(h, 252, qform_code, big);
    poke(h, 254, sform_code, big);
    for (int i = 0; i < 3; ++i) poke(h, 256 + 4 * i, quatern[i], big);
    for (int i = 0; i < 3; ++i) poke(h, 268 + 4 * i, qoffset[i], big);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) poke(h, 280 + 16 * r + 4 * c, srow[r][c], big);
    h.replace(344, magic.size(), magic);
    return h;
  }
  // A single .nii: header, the 4 extension bytes (none), then `data`.
  std::string nii(bool big, const std::string& data) const {
    return bytes(big) + std::string(static_cast<std::size_t>(vox_offset) - 348, '\0') + data;
  }
};

template <typename T>
void check_type(std::int16_t datatype, double offset) {
  const auto dir = scratch_dir();
  NiftiHeader h;
  h.datatype = datatype;
  h.bitpix = sizeof(T) * 8;
  for (bool big : {false, true}) {
    const std::string data = encode<T>(24, offset, big);
    const std::string tag = dir + "/t" + std::to_string(datatype) + (big ? "b" : "l");
    write_bytes(tag + ".nii", h.nii(big, data));
    write_bytes(tag + ".nii.gz", deflate_bytes(h.nii(big, data), true));
    NiftiHeader pair = h;
    pair.magic = "ni1";
    pair.vox_offset = 0;
    write_bytes(tag + ".hdr", pair.bytes(big));
    write_bytes(tag + ".img", data);
    for (const std::string& path : {tag + ".nii", tag + ".nii.gz", tag + ".hdr", tag + ".img"}) {
      Volume v = read_volume(path);
      ASSERT_EQ(v.dims, (std::array<std::int64_t, 3>{4, 3, 2})) << path;
      for (std::size_t i = 0; i < 24; ++i)
        ASSERT_FLOAT_EQ(v.values[i], static_cast<float>(static_cast<T>(offset + double(i)))) << path << " at " << i;
      EXPECT_EQ(v.spacing(), Eigen::Vector3d(0.5, 0.75, 2)) << path;  // pixdim alone
      EXPECT_EQ(v.origin(), Eigen::Vector3d(0, 0, 0)) << path;
      EXPECT_EQ(v.units, "");
    }
  }
}

Volume write_and_read(const std::string& path, const NiftiHeader& h, bool big = false) {
  write_bytes(path, h.nii(big, encode<std::int16_t>(24, 0, big)));
  return read_nifti(path);
}

}  // namespace

TEST(Nifti, EveryTypeByteOrderAndContainer) {
  check_type<std::uint8_t>(2, 200);
  check_type<std::int16_t>(4, -1024);
  check_type<std::int32_t>(8, -100000);
  check_type<float>(16, -0.25);
  check_type<double>(64, 1e6);
  check_type<std::int8_t>(256, -12);
  check_type<std::uint16_t>(512, 60000);
  check_type<std::uint32_t>(768, 3000000000.0);
  check_type<std::int64_t>(1024, -5);
  check_type<std::uint64_t>(1280, 7);
}

TEST(Nifti, SformIsPreferredOverQform) {
  const auto dir = scratch_dir();
  NiftiHeader h;
  h.qform_code = 1;
  h.sform_code = 2;
  const float srow[3][4] = {{-3, 0, 0.5f, 10}, {0, 3, 0, -20}, {0, 0, 2.5f, 30}};
  std::memcpy(h.srow, srow, sizeof srow);
  h.quatern[2] = 1;  // a qform that would turn 180 degrees about z
  Volume v = write_and_read(dir + "/s.nii", h, true);
  Eigen::Matrix4d A;
  A << -3, 0, 0.5, 10,  0, 3, 0, -20,  0, 0, 2.5, 30,  0, 0, 0, 1;
  EXPECT_TRUE(v.index_to_world.isApprox(A)) << v.index_to_world;
}

TEST(Nifti, QformQuaternionWithQfac) {
  const auto dir = scratch_dir();
  NiftiHeader h;
  h.qform_code = 1;
  h.quatern[2] = static_cast<float>(std::sqrt(0.5));  // 90 degrees about z
  h.pixdim[0] = -1;                                   // qfac flips the slice axis
  h.qoffset[0] = 5;
  h.qoffset[1] = 6;
  h.qoffset[2] = 7;
  Volume v = write_and_read(dir + "/q.nii", h);
  Eigen::Matrix4d A;
  A << 0, -0.75, 0, 5,  0.5, 0, 0, 6,  0, 0, -2, 7,  0, 0, 0, 1;
  EXPECT_TRUE(v.index_to_world.isApprox(A, 1e-6)) << v.index_to_world;
  // The same in metres becomes millimetres.
  h.xyzt_units = 1;
  Volume m = write_and_read(dir + "/m.nii", h);
  EXPECT_NEAR(m.spacing()[0], 500, 1e-3);
  EXPECT_NEAR(m.origin()[2], 7000, 1e-3);
}

TEST(Nifti, SlopeAndInterceptWhenSlopeIsSet) {
  const auto dir = scratch_dir();
  NiftiHeader h;
  h.scl_slope = 2;
  h.scl_inter = -1024;
  Volume v = write_and_read(dir + "/a.nii", h);
  EXPECT_EQ(v.values[0], -1024.0f);
  EXPECT_EQ(v.values[23], -978.0f);
  h.scl_slope = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(write_and_read(dir + "/nan.nii", h).values[23], 23.0f);
  h.scl_slope = 0;
  EXPECT_EQ(write_and_read(dir + "/zero.nii", h).values[23], 23.0f);
}

TEST(Nifti, BadInputNamesTheFileAndTheProblem) {
  const auto dir = scratch_dir();
  const std::string data = encode<std::int16_t>(24, 0, false);
  const NiftiHeader good;
  auto check = [&](const std::string& name, const std::string& content, const std::string& words) {
    write_bytes(dir + "/" + name, content);
    expect_file_error(read_nifti, dir + "/" + name, words);
  };
  check("trunc.nii", good.nii(false, data.substr(0, 30)), "truncated");
  check("long.nii", good.nii(false, data + "xy"), "disagrees");
  check("short.nii", good.bytes(false).substr(0, 200), "truncated");
  check("trunc.nii.gz", deflate_bytes(good.nii(false, data), true).substr(0, 40), "compressed data");
  check("gzhead.nii.gz", deflate_bytes(good.bytes(false).substr(0, 100), true), "truncated");
  NiftiHeader h = good;
  h.sizeof_hdr = 540;
  check("v2.nii", h.nii(false, data), "NIfTI-2");
  h.sizeof_hdr = 1234;
  check("size.nii", h.nii(false, data), "not a NIfTI-1 file");
  h = good;
  h.magic = "xx1";
  check("magic.nii", h.nii(false, data), "magic");
  h = good;
  h.dim[0] = 4;
  h.dim[4] = 5;
  check("4d.nii", h.nii(false, data), "only 3D");
  h = good;
  h.datatype = 128;  // RGB
  h.bitpix = 24;
  check("rgb.nii", h.nii(false, data), "unsupported NIfTI datatype 128");
  h = good;
  h.bitpix = 8;
  check("bitpix.nii", h.nii(false, data), "bitpix");
  h = good;
  h.dim[1] = h.dim[2] = h.dim[3] = 30000;
  check("huge.nii", h.nii(false, data), "exceed the limit");
  h = good;
  h.dim[2] = 0;
  check("zero.nii", h.nii(false, data), "positive");
  h = good;
  h.vox_offset = 100;
  check("offset.nii", h.bytes(false) + data, "vox_offset");
  // A small gzip whose header claims far more than deflate can hold: refused before inflating.
  h = good;
  h.dim[1] = h.dim[2] = 1000;
  h.dim[3] = 1000;
  check("bomb.nii.gz", deflate_bytes(h.nii(false, data), true), "cannot hold");
  h = good;
  h.sform_code = 1;  // all-zero srow
  check("sform.nii", h.nii(false, data), "degenerate");
  NiftiHeader pair = good;
  pair.magic = "ni1";
  pair.vox_offset = 0;
  write_bytes(dir + "/lonely.hdr", pair.bytes(false));
  expect_file_error(read_nifti, dir + "/lonely.hdr", "lonely.img");
  EXPECT_THROW(read_nifti(dir + "/absent.nii"), FileError);
}

TEST(Nifti, RealCtEqualsItsNrrdCopy) {
  Volume v = read_volume(shared_data("totalseg_abdomen/example_ct_sm.nii.gz"));
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{122, 101, 30}));
  EXPECT_TRUE(v.spacing().isApprox(Eigen::Vector3d(3, 3, 3)));
  EXPECT_EQ(v.value_range()[0], -1100.0f);
  EXPECT_EQ(v.value_range()[1], 1207.0f);
  EXPECT_EQ(v.original_type, ValueType::Int16);
  EXPECT_EQ(v.units, "");  // NIfTI does not say HU
  Volume n = read_volume(shared_data("totalseg_abdomen/raw/example_ct_sm.nhdr"));
  ASSERT_EQ(n.dims, v.dims);
  EXPECT_TRUE(n.values == v.values);
  // The NRRD copy rounds the origin to 4 decimals.
  EXPECT_TRUE(n.index_to_world.isApprox(v.index_to_world, 1e-6)) << v.index_to_world;
  EXPECT_LT((n.index_to_world - v.index_to_world).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Nifti, RealLabelMap) {
  Volume s = read_volume(shared_data("totalseg_abdomen/example_seg.nii.gz"));
  EXPECT_EQ(s.dims, (std::array<std::int64_t, 3>{122, 101, 30}));
  EXPECT_EQ(s.original_type, ValueType::UInt8);
  EXPECT_EQ(s.value_range()[0], 0.0f);
  EXPECT_EQ(s.value_range()[1], 117.0f);
  Volume n = read_volume(shared_data("totalseg_abdomen/raw/example_seg.nhdr"));
  EXPECT_TRUE(n.values == s.values);
}
