// Hostile input for the readers (issue 10): every file here is made by the test, and each must
// end in a FileError that names the file and the problem, at once, with a message that is
// valid UTF-8. Nothing may crash, hang, or allocate more than the file could hold.
#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <sinew/ray_sampling.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

using namespace sinew;
using namespace sinew::test;

namespace {

// Reads `path` with `read` and expects a FileError naming `path` and holding `words`, within
// two seconds, its message valid UTF-8.
template <typename Read>
void expect_refused(Read read, const std::string& path, const std::string& words) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    read(path);
    ADD_FAILURE() << path << " was accepted (wanted '" << words << "')";
  } catch (const FileError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find(words), std::string::npos) << "wanted '" << words << "' in: " << m;
    EXPECT_EQ(printable(m), m) << "not printable UTF-8: " << m;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(secs, 2.0) << path << " took " << secs << " s";
}

// A 4x3x2 int16 NRRD header with extra fields (each "key: value\n") and the given sizes.
std::string nrrd(const std::string& extra, const std::string& sizes = "4 3 2") {
  return "NRRD0004\ntype: short\ndimension: 3\nsizes: " + sizes + "\nendian: little\nencoding: raw\n" + extra;
}

const std::string kData = encode<std::int16_t>(24, 0, false);

}  // namespace

// Item 1: the "data file" pattern comes from the file and was a printf format: "%s" or "%n"
// crashed the process.
TEST(HostileNrrd, DataFilePatternIsNeverAPrintfFormat) {
  const auto dir = scratch_dir();
  for (const std::string pattern :
       {"slice%s.raw", "slice%n.raw", "slice%d%d.raw", "slice%x.raw", "s%ld.raw", "s%5$d.raw", "s%.3d.raw",
        "s%-3d.raw", "s%100d.raw", "s%%d.raw", "plain%"}) {
    const std::string path = dir + "/p.nhdr";
    write_bytes(path, nrrd("data file: " + pattern + " 1 2 1\n"));
    expect_refused(read_nrrd, path, "data file");
  }
}

TEST(HostileNrrd, DataFilePatternsThatAreAllowedStillRead) {
  const auto dir = scratch_dir();
  // %03d, a literal %% and %i: the names are formatted here, as printf would.
  for (int k = 0; k < 2; ++k)
    write_bytes(dir + "/a%b" + (k ? std::string("008") : std::string("007")) + ".raw",
                kData.substr(k * 24, 24));
  write_bytes(dir + "/z.nhdr", nrrd("data file: a%%b%03d.raw 7 8 1\n"));
  Volume v = read_nrrd(dir + "/z.nhdr");
  for (int i = 0; i < 24; ++i) ASSERT_EQ(v.values[i], i);
  // Negative indices with %d count down; %u cannot format them.
  for (int k = 0; k < 2; ++k) write_bytes(dir + "/n" + std::to_string(-k) + ".raw", kData.substr(k * 24, 24));
  write_bytes(dir + "/neg.nhdr", nrrd("data file: n%d.raw 0 -1 -1\n"));
  EXPECT_EQ(read_nrrd(dir + "/neg.nhdr").values[23], 23.0f);
  write_bytes(dir + "/negu.nhdr", nrrd("data file: n%u.raw 0 -1 -1\n"));
  expect_refused(read_nrrd, dir + "/negu.nhdr", "negative index");
}

// Item 2: the range was looped through with `i += step`, which overflowed and never ended.
TEST(HostileNrrd, DataFileRangesAreBoundedByTheSlicesFirst) {
  const auto dir = scratch_dir();
  const std::string path = dir + "/r.nhdr";
  const std::pair<std::string, std::string> cases[] = {
      {"s%d.raw 9223372036854775806 9223372036854775807 1", "not found"},  // 2 files: fine, but absent
      {"s%d.raw 0 9223372036854775807 1", "more than the 2 the sizes allow"},
      {"s%d.raw -9223372036854775808 9223372036854775807 1", "names 18446744073709551616 files"},
      {"s%d.raw 9223372036854775807 -9223372036854775808 -1", "more than the 2"},
      {"s%d.raw 1 100 1", "names 100 files"},
      {"s%d.raw 1 2 0", "step must be non-zero"},
      {"s%d.raw 1 5 -1", "lead from min to max"},
      {"s%d.raw 1 99999999999999999999 1", "out of range"},
      {"s%d.raw 1 two 1", "'two' is not a whole number"},
      {"s%d.raw 1 2 1 7", "out of range"},  // subdimension 1..3
      {"s%d.raw 1 6 1 1", "not found"},     // subdim 1: one file per row, 6 allowed
      {"s%d.raw 1 7 1 1", "more than the 6"},
      {"s%d.raw 1 2 1 2 9", "more than"},
  };
  for (const auto& [spec, words] : cases) {
    write_bytes(path, nrrd("data file: " + spec + "\n"));
    expect_refused(read_nrrd, path, words);
  }
  // LIST: at most one file per slice.
  write_bytes(path, nrrd("data file: LIST\na.raw\nb.raw\nc.raw\n"));
  expect_refused(read_nrrd, path, "LIST names 3 files, more than the 2");
}

// Items 7, 11, 12: numbers of the header, checked before they are used.
TEST(HostileNrrd, HeaderNumbersAreCheckedBeforeUse) {
  const auto dir = scratch_dir();
  const std::string path = dir + "/h.nrrd";
  const std::pair<std::string, std::string> cases[] = {
      {nrrd("\n", "inf 1 1"), "sizes: inf is not a whole number of voxels"},
      {nrrd("\n", "nan 1 1"), "sizes: nan is not a whole number of voxels"},
      {nrrd("\n", "1e300 1 1"), "sizes: 1e+300 voxels exceed the limit"},
      {nrrd("\n", "-1e300 1 1"), "dimensions must be positive"},
      {nrrd("\n", "2.5 3 2"), "sizes: 2.5 is not a whole number"},
      {nrrd("\n", "9223372036854775807 1 1"), "exceed the limit"},
      {nrrd("\n", "4 three 2"), "sizes: 'three' is not a number"},
      {nrrd("space directions: (nan,0,0) (0,1,0) (0,0,1)\n\n"),
       "space directions: nan is not a finite number"},
      {nrrd("space directions: (1,0,0) (0,inf,0) (0,0,1)\n\n"),
       "space directions: inf is not a finite number"},
      {nrrd("space directions: (1e300,0,0) (0,1e300,0) (0,0,1e300)\n\n"), "too large"},
      {nrrd("space origin: (inf,0,0)\n\n"), "space origin: inf is not a finite number"},
      {nrrd("spacings: nan 1 1\n\n"), "spacings: nan is not a finite number"},
      {nrrd("line skip: two\n\n"), "line skip: 'two' is not a whole number"},
      {nrrd("line skip: -1\n\n"), "line skip: -1 is out of range"},
      {nrrd("byte skip: 1e99\n\n"), "byte skip: '1e99' is not a whole number"},
      {nrrd("byte skip: 9223372036854775807\n\n"), "byte skip overflows"},
      {nrrd("byte skip: 99999999999999999999\n\n"), "byte skip: 99999999999999999999 is out of range"},
      {nrrd("byte skip: -2\n\n"), "out of range"},
      {"NRRD0004\ntype: short\ndimension: 1e400\nsizes: 4 3 2\nencoding: raw\n\n",
       "dimension: '1e400' is not a number"},
  };
  for (const auto& [text, words] : cases) {
    write_bytes(path, text + kData);
    expect_refused(read_nrrd, path, words);
  }
}

// Item 12: header bytes that are not UTF-8 come back escaped, never as an empty message.
TEST(HostileNrrd, MessagesQuotingTheFileAreValidUtf8) {
  const auto dir = scratch_dir();
  const std::string path = dir + "/u.nrrd";
  write_bytes(path, "NRRD0004\ntype: int16\xff\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n\n" + kData);
  expect_refused(read_nrrd, path, "unsupported NRRD type 'int16\\xff'");
  write_bytes(path, "NRRD0004\n\xc3\x28\x01 broken line without a colon" + std::string(300, 'x') + "\n\n");
  expect_refused(read_nrrd, path, "malformed NRRD header line: '\\xc3(\\x01 broken");
  // A long line is quoted in part only.
  try {
    read_nrrd(path);
  } catch (const FileError& e) {
    EXPECT_LT(std::string(e.what()).size(), path.size() + 200u);
  }
  // The escaping itself: valid sequences stay, invalid bytes and controls are escaped.
  EXPECT_EQ(printable("caf\xc3\xa9 \xe2\x82\xac"), "caf\xc3\xa9 \xe2\x82\xac");
  EXPECT_EQ(printable("a\xff"
                      "b\xc0\xaf"
                      "c\xed\xa0\x80"
                      "d\x00"
                      "e"),
            "a\\xffb\\xc0\\xafc\\xed\\xa0\\x80d");
  EXPECT_EQ(printable(std::string("d\0e", 3)), "d\\x00e");
  EXPECT_EQ(printable("tab\tnew\nline\r"), "tab\tnew\nline\\x0d");
  EXPECT_EQ(printable("\xf4\x90\x80\x80"), "\\xf4\\x90\\x80\\x80");  // beyond U+10FFFF
  EXPECT_EQ(std::string(Error("x\xfe").what()), "x\\xfe");
  EXPECT_EQ(std::string(FileError("/a/\xff.nrrd", "bad").what()), "/a/\\xff.nrrd: bad");
  EXPECT_EQ(FileError("/a/\xff.nrrd", "bad").path(), "/a/\xff.nrrd");
}

TEST(HostileMetaImage, HeaderNumbersAreCheckedBeforeUse) {
  const auto dir = scratch_dir();
  write_bytes(dir + "/d.raw", kData);
  auto mhd = [&](const std::string& over_key, const std::string& over_value) {
    std::string text;
    const std::pair<std::string, std::string> fields[] = {{"ObjectType", "Image"},
                                                          {"NDims", "3"},
                                                          {"DimSize", "4 3 2"},
                                                          {"ElementType", "MET_SHORT"},
                                                          {"ElementSpacing", "1 1 1"},
                                                          {"Offset", "0 0 0"},
                                                          {"TransformMatrix", "1 0 0 0 1 0 0 0 1"},
                                                          {"HeaderSize", "0"},
                                                          {"ElementDataFile", "d.raw"}};
    for (const auto& [k, v] : fields) text += k + " = " + (k == over_key ? over_value : v) + "\n";
    write_bytes(dir + "/m.mhd", text);
    return dir + "/m.mhd";
  };
  const std::array<std::string, 3> cases[] = {
      {"DimSize", "inf 3 2", "DimSize: inf is not a finite number"},
      {"DimSize", "1e300 3 2", "DimSize: 1e+300 voxels exceed the limit"},
      {"DimSize", "4.5 3 2", "DimSize: 4.5 is not a whole number of voxels"},
      {"DimSize", "0 3 2", "dimensions must be positive"},
      {"ElementSpacing", "nan 1 1", "ElementSpacing: nan is not a finite number"},
      {"Offset", "0 -inf 0", "Offset: -inf is not a finite number"},
      {"TransformMatrix", "1 0 0 0 nan 0 0 0 1", "TransformMatrix: nan is not a finite number"},
      {"TransformMatrix", "1e300 0 0 0 1e300 0 0 0 1e300", "degenerate"},
      {"HeaderSize", "1e300", "HeaderSize: 1e+300 is out of range"},
      {"HeaderSize", "2.5", "HeaderSize: 2.5 is not a whole number"},
      {"HeaderSize", "-7", "HeaderSize: -7 is out of range"},
      {"HeaderSize", "99999", "truncated"},
      {"NDims", "3.5", "only 2D and 3D"},
  };
  for (const auto& [key, value, words] : cases) {
    const std::string path = mhd(key, value);
    // The data file is named where the data is at fault.
    if (key == "HeaderSize" && value == "99999")
      expect_file_error(read_metaimage, path, words, dir + "/d.raw");
    else
      expect_refused(read_metaimage, path, words);
  }
  // Compressed: CompressedDataSize is checked as a byte count too.
  const std::string z = deflate_bytes(kData, false);
  write_bytes(dir + "/d.zraw", z);
  for (const auto& [size, words] :
       {std::pair<std::string, std::string>{"inf", "CompressedDataSize: inf is not a finite number"},
        {"1e300", "CompressedDataSize: 1e+300 is out of range"},
        {"3.5", "CompressedDataSize: 3.5 is not a whole number"},
        {"999999", "compressed data is truncated"}}) {
    write_bytes(dir + "/z.mhd",
                "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\nCompressedData = True\n"
                "CompressedDataSize = " +
                    size + "\nElementDataFile = d.zraw\n");
    if (size == "999999")
      expect_file_error(read_metaimage, dir + "/z.mhd", words, dir + "/d.zraw");
    else
      expect_refused(read_metaimage, dir + "/z.mhd", words);
  }
}

TEST(HostileNifti, NonFiniteGeometryAndOffsetsAreFileErrors) {
  const auto dir = scratch_dir();
  auto header = [] {
    std::string h(348, '\0');
    poke<std::int32_t>(h, 0, 348, false);
    const std::int16_t dim[8] = {3, 4, 3, 2, 1, 1, 1, 1};
    for (int i = 0; i < 8; ++i) poke(h, 40 + 2 * i, dim[i], false);
    poke<std::int16_t>(h, 70, 4, false);
    poke<std::int16_t>(h, 72, 16, false);
    for (int i = 0; i < 8; ++i) poke(h, 76 + 4 * i, 1.0f, false);
    poke(h, 108, 352.0f, false);
    h[123] = 2;
    h.replace(344, 3, "n+1");
    return h;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  struct Case {
    std::size_t offset;
    float value;
    std::int16_t qform, sform;
    std::string words;
  };
  const Case cases[] = {
      {80, nan, 0, 0, "pixdim[1] is nan"},
      {84, inf, 0, 0, "pixdim[2] is inf"},
      {88, -inf, 1, 0, "pixdim[3] is -inf"},
      {256, nan, 1, 0, "not finite"},  // quatern_b
      {268, inf, 1, 0, "not finite"},  // qoffset_x
      {280, nan, 0, 1, "not finite"},  // srow_x[0]
      {300, inf, 0, 1, "not finite"},  // srow_y[1]
      {108, inf, 0, 0, "bad NIfTI vox_offset inf"},
      {108, 3e38f, 0, 0, "bad NIfTI vox_offset"},
      {108, nan, 0, 0, "bad NIfTI vox_offset nan"},
      {108, 352.5f, 0, 0, "bad NIfTI vox_offset 352.5"},
  };
  for (const auto& c : cases) {
    std::string h = header();
    if (c.sform) {
      poke<std::int16_t>(h, 254, c.sform, false);
      for (int r = 0; r < 3; ++r) poke(h, 280 + 16 * r + 4 * r, 1.0f, false);
    }
    if (c.qform) poke<std::int16_t>(h, 252, c.qform, false);
    poke(h, c.offset, c.value, false);
    write_bytes(dir + "/n.nii", h + std::string(4, '\0') + kData);
    expect_refused(read_nifti, dir + "/n.nii", c.words);
  }
  // The same header reads when it is sound.
  write_bytes(dir + "/ok.nii", header() + std::string(4, '\0') + kData);
  EXPECT_EQ(read_nifti(dir + "/ok.nii").values[23], 23.0f);
}

TEST(HostileSlcAndRaw, OutOfRangeNumbersAreFileErrors) {
  const auto dir = scratch_dir();
  write_bytes(dir + "/s.slc", "11111\n99999999999999999999 3 2\n8\n1 1 1\n1\n2\n0\n0\n0 0 X");
  expect_refused(read_slc, dir + "/s.slc", "SLC size is not an integer");
  write_bytes(dir + "/s.slc", "11111\n4 3 2\n8\ninf 1 1\n1\n2\n0\n0\n0 0 X");
  expect_refused(read_slc, dir + "/s.slc", "SLC spacing is not a number");

  write_bytes(dir + "/r.raw", kData);
  RawLayout l;
  l.dims = {4, 3, 2};
  l.header_bytes = std::numeric_limits<std::int64_t>::max();
  expect_refused([&](const std::string& p) { return read_raw(p, l); }, dir + "/r.raw",
                 "file length disagrees");
  l.header_bytes = 0;
  l.spacing = {1, std::numeric_limits<double>::infinity(), 1};
  expect_refused([&](const std::string& p) { return read_raw(p, l); }, dir + "/r.raw",
                 "spacing must be positive and finite");
  l.spacing = {1, 1, 1};
  l.origin = {0, std::numeric_limits<double>::quiet_NaN(), 0};
  expect_refused([&](const std::string& p) { return read_raw(p, l); }, dir + "/r.raw",
                 "origin must be finite");
  l.origin = {0, 0, 0};
  l.dims = {std::int64_t(1) << 40, std::int64_t(1) << 40, 1};
  expect_refused([&](const std::string& p) { return read_raw(p, l); }, dir + "/r.raw", "exceed the limit");
}

// Item 7: a NaN voxel must not become the range (it was the VDB background, and every voxel
// was dropped); an all-NaN volume has no range at all.
TEST(HostileValues, ValueRangeSkipsNonFiniteVoxels) {
  Volume v({3, 2, 2}, 5.0f);
  v.values[0] = std::numeric_limits<float>::quiet_NaN();
  v.values[3] = -std::numeric_limits<float>::infinity();
  v.values[7] = -2.0f;
  v.values[9] = std::numeric_limits<float>::infinity();
  v.values[11] = 8.0f;
  EXPECT_EQ(v.value_range(), (std::array<float, 2>{-2.0f, 8.0f}));
  Volume nan({2, 2, 2}, std::numeric_limits<float>::quiet_NaN());
  nan.source = "/data/nan.nrrd";
  try {
    nan.value_range();
    ADD_FAILURE() << "an all-NaN volume gave a range";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/data/nan.nrrd: has no finite values"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(Volume().value_range(), (std::array<float, 2>{0.0f, 0.0f}));
  // Read from a file: the first voxel NaN.
  const auto dir = scratch_dir();
  std::string data = encode<float>(24, 1, false);
  const float q = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&data[0], &q, 4);
  write_bytes(dir + "/f.nrrd",
              "NRRD0004\ntype: float\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n\n" + data);
  EXPECT_EQ(read_nrrd(dir + "/f.nrrd").value_range(), (std::array<float, 2>{2.0f, 24.0f}));
}

// Item 5: one mark with a 2,000 px brush made 12.6 million rays.
TEST(HostileBrush, RadiusIsBounded) {
  Camera c;
  c.origin = {0, -100, 0};
  c.look_at = {0, 0, 0};
  c.up = {0, 0, 1};
  EXPECT_EQ(brush_offsets(3).size(), 29u);  // the default: unchanged
  EXPECT_EQ(brush_offsets(kMaxBrushRadiusPx).size(), 7845u);
  EXPECT_EQ(brush_offsets(-1).size(), 1u);
  EXPECT_EQ(brush_rays(c, 400, 400, 0).size(), 1u);
  for (double r :
       {2000.0, 50.5, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    try {
      brush_rays(c, 400, 400, r);
      ADD_FAILURE() << "radius " << r << " accepted";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_TRUE(m.find("limit of 50 px") != std::string::npos || m.find("NaN") != std::string::npos) << m;
    }
  }
}
