#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <Eigen/LU>

#include <filesystem>
#include <fstream>
#include <sstream>

using namespace sinew;
using namespace sinew::test;
namespace fs = std::filesystem;

namespace {

const std::string kTotalSeg = "totalseg_abdomen/example_ct_dicom";
const std::string kVhfSample = "vhf_lower_limb/dicom_sample";


std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// A copy of a DICOM file whose SeriesInstanceUID (explicit VR little endian) ends in
// another digit: the same image in another series.
std::string with_other_series(const std::string& dicom) {
  std::string bytes = slurp(dicom);
  const auto at = bytes.find(std::string("\x20\x00\x0e\x00UI", 6));
  EXPECT_NE(at, std::string::npos);
  const std::size_t length = static_cast<unsigned char>(bytes[at + 6]) | static_cast<unsigned char>(bytes[at + 7]) << 8;
  std::size_t last = at + 8 + length - 1;
  if (bytes[last] == '\0') --last;  // UIDs are padded with a NUL to even length
  bytes[last] = bytes[last] == '9' ? '8' : '9';
  return bytes;
}

}  // namespace

TEST(Dicom, Jpeg2000CtSeries) {
  Volume v = read_volume(shared_data(kTotalSeg));
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{512, 512, 20}));
  EXPECT_NEAR(v.spacing()[0], 0.9765625, 1e-9);
  EXPECT_NEAR(v.spacing()[1], 0.9765625, 1e-9);
  EXPECT_NEAR(v.spacing()[2], 2.0, 1e-9);  // from the positions; SliceThickness says 3
  EXPECT_NEAR(v.origin()[2], -804.5, 1e-9);
  EXPECT_NEAR(v.index_to_world(2, 3) + 19 * v.index_to_world(2, 2), -766.5, 1e-9);
  // Stored 0..2863 with RescaleIntercept -1024.
  EXPECT_EQ(v.value_range()[0], -1024.0f);
  EXPECT_EQ(v.value_range()[1], 2863.0f - 1024.0f);
  EXPECT_EQ(v.units, "HU");
  EXPECT_EQ(v.original_type, ValueType::UInt16);
  // Soft tissue and air are both there (decoded images, not noise or zeros).
  std::size_t air = 0, soft = 0;
  for (float x : v.values) air += x < -900, soft += x > -100 && x < 100;
  EXPECT_GT(air, v.values.size() / 10);
  EXPECT_GT(soft, v.values.size() / 20);
}

TEST(Dicom, SlicesAreSortedByPositionNotByName) {
  const auto dir = scratch_dir();
  const auto files = files_in(shared_data(kTotalSeg));
  // Names that sort in the reverse order of the positions.
  for (std::size_t k = 0; k < files.size(); ++k)
    fs::copy_file(files[k], dir + "/" + std::to_string(100 - k) + ".dcm");
  write_bytes(dir + "/README.txt", "not a DICOM file: skipped\n");
  Volume shuffled = read_dicom_series(dir);
  Volume original = read_dicom_series(shared_data(kTotalSeg));
  EXPECT_TRUE(shuffled.values == original.values);
  EXPECT_TRUE(shuffled.index_to_world.isApprox(original.index_to_world));
}

TEST(Dicom, SingleFile) {
  const auto files = files_in(shared_data(kTotalSeg));
  Volume v = read_volume(files.front());  // no extension: found by its DICM preamble
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{512, 512, 1}));
  EXPECT_EQ(v.units, "HU");
  Volume knee = read_volume(shared_data(kVhfSample + "/vhf.481.dcm"));
  EXPECT_EQ(knee.original_type, ValueType::Int16);
  EXPECT_EQ(knee.origin(), Eigen::Vector3d(0, 0, 480));
  EXPECT_EQ(knee.value_range()[0], -1024.0f);
  EXPECT_EQ(knee.value_range()[1], 2114.0f - 1024.0f);
}

TEST(Dicom, TwoKneeSlices) {
  const auto dir = scratch_dir();
  for (const char* f : {"vhf.481.dcm", "vhf.482.dcm"}) fs::copy_file(shared_data(kVhfSample + "/" + f), dir + "/" + f);
  Volume v = read_dicom_series(dir);
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{512, 512, 2}));
  EXPECT_EQ(v.spacing(), Eigen::Vector3d(1, 1, 1));
  EXPECT_EQ(v.origin(), Eigen::Vector3d(0, 0, 480));
}

// The VHF sample holds ankle (z 99, 100) and knee (z 480, 481) slices of one series: a dense
// volume cannot hold the gap, so the reader refuses it rather than stretch the spacing.
TEST(Dicom, UnevenlySpacedSeriesIsAnError) {
  expect_file_error(read_dicom_series, shared_data(kVhfSample), "not evenly spaced");
  expect_file_error(read_dicom_series, shared_data(kVhfSample), "380");
}

TEST(Dicom, MixedSeriesIsAnError) {
  const auto dir = scratch_dir();
  fs::copy_file(shared_data(kVhfSample + "/vhf.481.dcm"), dir + "/a.dcm");
  write_bytes(dir + "/b.dcm", with_other_series(shared_data(kVhfSample + "/vhf.482.dcm")));
  expect_file_error(read_dicom_series, dir, "holds 2 DICOM series");
  expect_file_error(read_volume, dir, "holds 2 DICOM series");
  // Two real sets: the TotalSegmentator files carry an empty SeriesInstanceUID.
  const auto mixed = dir + "/mixed";
  fs::create_directories(mixed);
  const auto ct = files_in(shared_data(kTotalSeg));
  fs::copy_file(ct[0], mixed + "/ct0");
  fs::copy_file(ct[1], mixed + "/ct1");
  fs::copy_file(shared_data(kVhfSample + "/vhf.481.dcm"), mixed + "/knee.dcm");
  expect_file_error(read_dicom_series, mixed, "holds 2 DICOM series");
}

TEST(Dicom, BadFoldersAndFiles) {
  const auto dir = scratch_dir();
  expect_file_error(read_dicom_series, dir, "no DICOM images");
  fs::copy_file(shared_data(kVhfSample + "/vhf.481.dcm"), dir + "/a.dcm");
  fs::copy_file(shared_data(kVhfSample + "/vhf.481.dcm"), dir + "/b.dcm");
  expect_file_error(read_dicom_series, dir, "same position");
  // A cut file: its name is in the message, whichever pass finds it.
  const auto cut = dir + "/cut";
  fs::create_directories(cut);
  fs::copy_file(shared_data(kVhfSample + "/vhf.481.dcm"), cut + "/a.dcm");
  const std::string bytes = slurp(shared_data(kVhfSample + "/vhf.482.dcm"));
  write_bytes(cut + "/b.dcm", bytes.substr(0, bytes.size() / 2));
  expect_file_error(read_dicom_series, cut, "truncated", cut + "/b.dcm");
  // Cut JPEG 2000 fragments are found by the structure check, before GDCM or the decoder.
  const std::string j2k = slurp(files_in(shared_data(kTotalSeg)).front());
  write_bytes(dir + "/cut.j2k.dcm", j2k.substr(0, j2k.size() - 10));
  expect_file_error(read_dicom_series, dir + "/cut.j2k.dcm", "truncated");
  // A broken JPEG 2000 code stream in sound fragments fails in the decoder.
  std::string broken = j2k;
  const auto siz = broken.find("\xff\x4f\xff\x51");
  ASSERT_NE(siz, std::string::npos);
  for (std::size_t i = siz + 4; i < siz + 40; ++i) broken[i] = '\0';
  write_bytes(dir + "/broken.j2k.dcm", broken);
  expect_file_error(read_dicom_series, dir + "/broken.j2k.dcm", "cannot decode");
  const auto junk = dir + "/junk";
  fs::create_directories(junk);
  write_bytes(junk + "/x.dcm", std::string(128, '\0') + "DICM" + std::string(40, '\xff'));
  expect_file_error(read_dicom_series, junk + "/x.dcm", "DICOM");
  EXPECT_THROW(read_dicom_series(dir + "/absent"), FileError);
}

// TotalSegmentator's labels of this series (a NIfTI, RAS) must land on tissue of the DICOM
// volume (LPS) through both affines: checks the geometry of both readers end to end.
TEST(Dicom, NiftiLabelsLandOnTheSeriesTissue) {
  Volume ct = read_dicom_series(shared_data(kTotalSeg));
  Volume seg = read_volume(shared_data("totalseg_abdomen/example_seg_dicom.nii.gz"));
  Eigen::Matrix4d ras_to_lps = Eigen::Matrix4d::Identity();
  ras_to_lps(0, 0) = ras_to_lps(1, 1) = -1;
  const Eigen::Matrix4d seg_to_ct = ct.index_to_world.inverse() * ras_to_lps * seg.index_to_world;
  std::size_t labelled = 0, tissue = 0;
  for (std::int64_t k = 0; k < seg.dims[2]; ++k)
    for (std::int64_t j = 0; j < seg.dims[1]; ++j)
      for (std::int64_t i = 0; i < seg.dims[0]; ++i) {
        if (seg.at(i, j, k) == 0) continue;
        const Eigen::Vector4d c = seg_to_ct * Eigen::Vector4d(double(i), double(j), double(k), 1);
        const Eigen::Vector3d r = c.head<3>().array().round();
        ASSERT_LT((c.head<3>() - r).norm(), 1e-6) << "grids do not line up";
        ASSERT_TRUE(r.minCoeff() >= 0 && r[0] < ct.dims[0] && r[1] < ct.dims[1] && r[2] < ct.dims[2]);
        ++labelled;
        tissue += ct.at(std::int64_t(r[0]), std::int64_t(r[1]), std::int64_t(r[2])) > -200;
      }
  EXPECT_GT(labelled, 100000u);
  EXPECT_GT(double(tissue) / double(labelled), 0.95);
}
