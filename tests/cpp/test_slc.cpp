#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

using namespace sinew;
using namespace sinew::test;

namespace {

// Header of a 4x3x2 SLC file (0.5 x 0.75 x 2 mm) with a 2x2 icon, as VTK's writer lays it out.
std::string slc_header(int compression, const std::string& size = "4 3 2", int bits = 8) {
  return "11111\n" + size + "\n" + std::to_string(bits) + "\n0.5 0.75 2\n1\n2\n0\n" +
         std::to_string(compression) + "\n2 2 X" + std::string(12, '\x7f');
}

// Slice z of the test volume: values 10*z + i, with a repeated run at its start.
std::string slice(int z) {
  std::string s(12, '\0');
  for (int i = 0; i < 12; ++i) s[i] = static_cast<char>(i < 5 ? 200 : 10 * z + i);
  return s;
}

// Run-length codes for slice(): a repeat run of 5, a literal run of 7, the 0 terminator.
std::string rle(int z) {
  const std::string s = slice(z);
  return std::string("\x05") + s[0] + static_cast<char>(0x80 | 7) + s.substr(5) + std::string(1, '\0');
}

std::string rle_slices() {
  std::string out;
  for (int z = 0; z < 2; ++z) out += std::to_string(rle(z).size()) + " X" + rle(z);
  return out;
}

void check_volume(const Volume& v) {
  ASSERT_EQ(v.dims, (std::array<std::int64_t, 3>{4, 3, 2}));
  for (int z = 0; z < 2; ++z)
    for (int i = 0; i < 12; ++i)
      ASSERT_EQ(v.values[z * 12 + i], static_cast<float>(static_cast<unsigned char>(slice(z)[i]))) << z << " " << i;
  EXPECT_EQ(v.spacing(), Eigen::Vector3d(0.5, 0.75, 2));
  EXPECT_EQ(v.origin(), Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(v.original_type, ValueType::UInt8);
}

}  // namespace

TEST(Slc, RawAndRunLengthSlices) {
  const auto dir = scratch_dir();
  write_bytes(dir + "/raw.slc", slc_header(0) + slice(0) + slice(1));
  check_volume(read_volume(dir + "/raw.slc"));
  write_bytes(dir + "/rle.slc", slc_header(1) + rle_slices());
  check_volume(read_volume(dir + "/rle.slc"));
  // Without an icon the samples follow the 'X' at once; a raw sample may be whitespace.
  std::string head = slc_header(0);
  head = head.substr(0, head.size() - 12 - 5) + "0 0 X";
  std::string data(24, ' ');
  write_bytes(dir + "/noicon.slc", head + data);
  EXPECT_EQ(read_slc(dir + "/noicon.slc").values[0], float(' '));
}

TEST(Slc, BadInputNamesTheFileAndTheProblem) {
  const auto dir = scratch_dir();
  auto check = [&](const std::string& name, const std::string& content, const std::string& words) {
    write_bytes(dir + "/" + name, content);
    expect_file_error(read_slc, dir + "/" + name, words);
  };
  check("magic.slc", "12345\n4 3 2\n", "magic number");
  check("bits.slc", slc_header(0, "4 3 2", 16) + slice(0) + slice(1), "8-bit");
  check("trunc.slc", slc_header(0) + slice(0), "truncated");
  check("long.slc", slc_header(0) + slice(0) + slice(1) + "extra", "disagrees");
  check("comp.slc", slc_header(2) + slice(0) + slice(1), "unsupported SLC compression 2");
  check("huge.slc", slc_header(0, "100000 100000 100000"), "exceed the limit");
  check("zero.slc", slc_header(0, "4 0 2"), "positive");
  check("bomb.slc", slc_header(1, "1000 1000 1000") + rle_slices(), "truncated");
  check("header.slc", "11111\n4 3", "truncated before");
  check("word.slc", "11111\n4 three 2\n", "not an integer");
  check("marker.slc", "11111\n4 3 2\n8\n0.5 0.75 2\n1\n2\n0\n0\n2 2 Y", "marker");
  // Run-length data that overflows a slice, stops short, or runs past its size.
  std::string over = "\x7f\x01" + std::string(1, '\0');
  check("over.slc", slc_header(1) + "3 X" + over, "more than one slice");
  check("under.slc", slc_header(1) + "3 X\x03\x01" + std::string(1, '\0') + rle_slices(), "decodes to 3 of 12");
  check("literal.slc", slc_header(1) + "2 X\x8c\x01" + rle_slices(), "passes its end");
  check("rletrunc.slc", slc_header(1) + "500 X" + rle(0), "truncated");
}
