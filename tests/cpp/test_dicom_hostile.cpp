// Hostile DICOM files (issue 10, item 3): GDCM asserts on malformed input, and the assert
// aborts the process (Python, the CLI, Blender). Every file here is made by the test, by hand or
// by cutting and corrupting real files; each must end in a FileError. They are read in a child
// process, so that an abort fails the test with its signal instead of killing the test program.
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>


using namespace sinew;
using namespace sinew::test;
namespace fs = std::filesystem;

namespace {


const std::string kExplicitLE = "1.2.840.10008.1.2.1";

std::string le16(unsigned v) { return std::string{char(v & 0xff), char(v >> 8 & 0xff)}; }
std::string le32(std::uint32_t v) { return le16(v & 0xffff) + le16(v >> 16); }
std::string tag(unsigned g, unsigned e) { return le16(g) + le16(e); }

// An explicit VR little endian element.
std::string el(unsigned g, unsigned e, const std::string& vr, const std::string& value) {
  const bool wide = vr == "OB" || vr == "OW" || vr == "SQ" || vr == "UN" || vr == "UT" || vr == "OF";
  return tag(g, e) + vr +
         (wide ? le16(0) + le32(static_cast<std::uint32_t>(value.size()))
               : le16(static_cast<unsigned>(value.size()))) +
         value;
}
std::string el_undefined(unsigned g, unsigned e, const std::string& vr) {
  return tag(g, e) + vr + le16(0) + le32(0xffffffffu);
}
std::string item(const std::string& body) {
  return tag(0xfffe, 0xe000) + le32(static_cast<std::uint32_t>(body.size())) + body;
}
std::string item_undefined(const std::string& body) {
  return tag(0xfffe, 0xe000) + le32(0xffffffffu) + body + tag(0xfffe, 0xe00d) + le32(0);
}
std::string sequence_end() { return tag(0xfffe, 0xe0dd) + le32(0); }

// A Part 10 file: preamble, meta group with the transfer syntax, then `dataset`.
std::string part10(const std::string& dataset, const std::string& syntax = kExplicitLE) {
  std::string ts = syntax;
  if (ts.size() % 2) ts += '\0';
  return std::string(128, '\0') + "DICM" + el(0x0002, 0x0001, "OB", std::string("\0\1", 2)) +
         el(0x0002, 0x0010, "UI", ts) + dataset;
}

// A minimal 2x2 16-bit CT image (explicit VR little endian).
std::string image_elements(const std::string& extra = "") {
  return el(0x0008, 0x0060, "CS", "CT") + el(0x0020, 0x0032, "DS", "0\\0\\0 ") + extra +
         el(0x0028, 0x0002, "US", le16(1)) + el(0x0028, 0x0010, "US", le16(2)) +
         el(0x0028, 0x0011, "US", le16(2)) + el(0x0028, 0x0100, "US", le16(16)) +
         el(0x0028, 0x0101, "US", le16(16)) + el(0x0028, 0x0103, "US", le16(1));
}
std::string pixels() { return el(0x7fe0, 0x0010, "OW", std::string("\1\0\2\0\3\0\4\0", 8)); }

// Runs read_dicom_series on inputs make(0) .. make(count - 1) (a name and the bytes) in a child
// process limited to 2 GiB, and expects every one to end in a FileError (or, where `may_read`,
// a volume): an abort fails the test with its signal instead of killing the test program.
using Make = std::function<std::pair<std::string, std::string>(std::size_t)>;
[[noreturn]] void read_all_in_child(std::size_t count, const Make& make, const std::string& dir,
                                    bool may_read) {
  limit_address_space(std::size_t(2) << 30);
  int failures = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const auto [name, bytes] = make(i);
    const std::string path = dir + "/x.dcm";
    fs::remove(path);  // a new file: ext4 flushes a file truncated and rewritten on close (slow)
    write_bytes(path, bytes);
    try {
      read_dicom_series(path);
      if (!may_read) {
        std::fprintf(stderr, "accepted: %s\n", name.c_str());
        ++failures;
      }
    } catch (const FileError& e) {
      if (printable(e.what()) != e.what()) ++failures;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s: not a FileError: %s\n", name.c_str(), e.what());
      ++failures;
    }
  }
  std::fprintf(stderr, "%d failures\n", failures);
  std::exit(failures == 0 ? 0 : 1);
}

void expect_all_refused(std::size_t count, const Make& make, const std::string& dir, bool may_read = false) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(read_all_in_child(count, make, dir, may_read), ::testing::ExitedWithCode(0), "0 failures");
}

void expect_all_refused(const std::vector<std::pair<std::string, std::string>>& inputs,
                        const std::string& dir) {
  expect_all_refused(
      inputs.size(), [&](std::size_t i) { return inputs[i]; }, dir);
}

bool long_vr(const std::string& vr) {
  for (const char* v : {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"})
    if (vr == v) return true;
  return false;
}

}  // namespace

TEST(HostileDicom, HandMadeFilesAreSoundBeforeTheyAreBroken) {
  const auto dir = scratch_dir();
  write_bytes(dir + "/ok.dcm", part10(image_elements() + pixels()));
  Volume v = read_dicom_series(dir + "/ok.dcm");
  EXPECT_EQ(v.dims, (std::array<std::int64_t, 3>{2, 2, 1}));
  EXPECT_EQ(v.values[3], 4.0f);
  // A sequence of defined and undefined length, items of both kinds: still sound.
  const std::string seq =
      el(0x0008, 0x1140, "SQ",
         item(el(0x0008, 0x1150, "UI", "1.20")) + item_undefined(el(0x0008, 0x1155, "UI", "3.40")));
  const std::string useq =
      el_undefined(0x0008, 0x1115, "SQ") + item_undefined(el(0x0008, 0x1150, "UI", "1.20")) + sequence_end();
  write_bytes(dir + "/seq.dcm", part10(image_elements(seq + useq) + pixels()));
  EXPECT_EQ(read_dicom_series(dir + "/seq.dcm").values[0], 1.0f);
}

TEST(HostileDicom, CraftedStructuresEndInFileErrors) {
  const auto dir = scratch_dir();
  const std::string img = image_elements();
  std::string deep = el(0x0008, 0x0016, "UI", "1.2");
  for (int i = 0; i < 5000; ++i)
    deep = el_undefined(0x0008, 0x1140, "SQ") + item_undefined(deep) + sequence_end();
  const std::vector<std::pair<std::string, std::string>> inputs = {
      {"meta only", part10("")},
      {"meta then 2 bytes", part10("\x08\x00")},
      {"meta then a cut tag", part10(tag(0x0008, 0x0060) + "C")},
      {"element longer than the file", part10(img + tag(0x0010, 0x0010) + "PN" + le16(0xfff0) + "abc")},
      {"pixel data longer than the file",
       part10(img + tag(0x7fe0, 0x0010) + "OW" + le16(0) + le32(0x7ffffff0u) + "ab")},
      {"unknown VR", part10(img + tag(0x0010, 0x0010) + "ZZ" + le16(2) + "ab" + pixels())},
      {"undefined length on US",
       part10(tag(0x0028, 0x0010) + "UL" + le16(0) + le32(0xffffffffu) + img + pixels())},
      {"undefined length on OB", part10(img + el_undefined(0x0009, 0x0010, "OB") + pixels())},
      {"item outside a sequence", part10(img + item("") + pixels())},
      {"sequence end outside a sequence", part10(img + sequence_end() + pixels())},
      {"item end outside an item", part10(img + tag(0xfffe, 0xe00d) + le32(0) + pixels())},
      {"sequence without end",
       part10(img + pixels() + el_undefined(0x0009, 0x1140, "SQ") + item_undefined(""))},
      {"item without end", part10(img + el_undefined(0x0008, 0x1140, "SQ") + tag(0xfffe, 0xe000) +
                                  le32(0xffffffffu) + el(0x0008, 0x1150, "UI", "12"))},
      {"item longer than its sequence",
       part10(img + el(0x0008, 0x1140, "SQ", tag(0xfffe, 0xe000) + le32(100) + "abcd") + pixels())},
      {"element past its item",
       part10(img + el(0x0008, 0x1140, "SQ", item(tag(0x0008, 0x1150) + "UI" + le16(40) + "1.2")) +
              pixels())},
      {"non-item in a sequence",
       part10(img + el(0x0008, 0x1140, "SQ", el(0x0008, 0x1150, "UI", "12")) + pixels())},
      {"odd length in an item",
       part10(img + el(0x0008, 0x1140, "SQ", item(el(0x0008, 0x1150, "UI", "1.2.3"))) + pixels())},
      {"duplicate in an item",
       part10(
           img +
           el(0x0008, 0x1140, "SQ", item(el(0x0008, 0x1150, "UI", "12") + el(0x0008, 0x1150, "UI", "34"))) +
           pixels())},
      {"sequences 5000 deep", part10(img + deep + pixels())},
      {"UN of undefined length holding junk",
       part10(img + el_undefined(0x0009, 0x1001, "UN") + "junkjunkjunk" + pixels())},
      {"pixel data as a sequence", part10(img + el(0x7fe0, 0x0010, "SQ", item("")))},
      {"fragments without end", part10(img + el_undefined(0x7fe0, 0x0010, "OB") + item("") + item("ab"))},
      {"fragment longer than the file",
       part10(img + el_undefined(0x7fe0, 0x0010, "OB") + item("") + tag(0xfffe, 0xe000) + le32(1000) + "ab")},
      {"fragment of undefined length", part10(img + el_undefined(0x7fe0, 0x0010, "OB") + item("") +
                                              tag(0xfffe, 0xe000) + le32(0xffffffffu) + sequence_end())},
      {"junk in the fragments", part10(img + el_undefined(0x7fe0, 0x0010, "OB") + item("") +
                                       el(0x0008, 0x0016, "UI", "12") + sequence_end())},
      {"meta with a sequence", std::string(128, '\0') + "DICM" + el(0x0002, 0x0001, "SQ", "") +
                                   el(0x0002, 0x0010, "UI", kExplicitLE + '\0') + img + pixels()},
      {"meta of undefined length", std::string(128, '\0') + "DICM" + el_undefined(0x0002, 0x0001, "OB") +
                                       el(0x0002, 0x0010, "UI", kExplicitLE + '\0') + img + pixels()},
      {"meta without transfer syntax",
       std::string(128, '\0') + "DICM" + el(0x0002, 0x0001, "OB", std::string("\0\1", 2)) + img + pixels()},
      {"implicit with a cut length",
       part10(tag(0x0008, 0x0060) + le32(2) + "CT" + tag(0x0028, 0x0010) + "\x02", "1.2.840.10008.1.2")},
      {"implicit item start at top", part10(tag(0xfffe, 0xe000) + le32(0) + "abcd", "1.2.840.10008.1.2")},
      {"deflated junk", part10("this is not deflate data at all", "1.2.840.10008.1.2.1.99")},
      {"Digitex tag", part10(img + tag(0x00ff, 0x4aa5) + "OB" + le16(0) + le32(0))},
      {"no DICM, .dcm name, junk", "junk that is not DICOM"},
      {"preamble then nothing", std::string(128, '\0') + "DICM"},
      {"preamble then junk", std::string(128, '\0') + "DICM" + std::string(40, '\xff')},
  };
  expect_all_refused(inputs, dir);
}

// The 1.4 KB file of the issue was a cut real file: cut and corrupt real files at many places.
TEST(HostileDicom, CutAndCorruptedRealFilesEndInFileErrors) {
  const auto dir = scratch_dir();
  for (const std::string file :
       {"totalseg_abdomen/example_ct_dicom/CT.1.3.12.2.1107.5.1.4.60064.30000022120808113428000016573",
        "vhf_lower_limb/dicom_sample/vhf.481.dcm"}) {
    const std::string real = slurp(shared_data(file));
    ASSERT_GT(real.size(), 4000u);
    const std::size_t pixel = real.find(std::string("\xe0\x7f\x10\x00", 4));
    ASSERT_NE(pixel, std::string::npos);
    // Cut at every byte of the header, then every 4099th.
    std::vector<std::size_t> cuts;
    for (std::size_t n = 0; n < real.size(); n += n < pixel + 16 ? 1 : 4099) cuts.push_back(n);
    expect_all_refused(
        cuts.size(),
        [&](std::size_t i) {
          return std::make_pair("cut at " + std::to_string(cuts[i]), real.substr(0, cuts[i]));
        },
        dir);
    // Every element header's length made larger, smaller, odd, undefined or huge.
    std::vector<std::pair<std::size_t, std::uint32_t>> edits;  // where, new length
    std::vector<bool> wide;
    for (std::size_t at = 132; at + 12 <= real.size();) {
      const bool lv = long_vr(real.substr(at + 4, 2));
      const std::size_t lat = at + (lv ? 8 : 6);
      const auto byte = [&](std::size_t k) { return std::uint32_t(std::uint8_t(real[lat + k])); };
      const std::uint32_t len =
          lv ? byte(0) | byte(1) << 8 | byte(2) << 16 | byte(3) << 24 : byte(0) | byte(1) << 8;
      for (std::uint32_t v :
           {0xffffffffu, 0x7fffffffu, 0xfff0u, len + 2, len ? len - 1 : 1u, len + 1, len + 4096})
        edits.push_back({lat, lv ? v : v & 0xffff}), wide.push_back(lv);
      if (at == pixel || len == 0xffffffffu) break;
      at = lat + (lv ? 4 : 2) + len;
    }
    ASSERT_GT(edits.size(), 100u);
    expect_all_refused(
        edits.size(),
        [&](std::size_t i) {
          std::string b = real;
          b.replace(edits[i].first, wide[i] ? 4 : 2, wide[i] ? le32(edits[i].second) : le16(edits[i].second));
          return std::make_pair(
              "length at " + std::to_string(edits[i].first) + " = " + std::to_string(edits[i].second), b);
        },
        dir, /*may_read=*/true);  // a length cut inside a value can still leave a readable file
  }
}

// The fuzzer's findings: an image pixel attribute of the wrong VR or length made GDCM's
// Attribute assert, and so did a SamplesPerPixel above 4 in GDCM's decoder (a series folder
// reads each file's header the same way).
TEST(HostileDicom, PixelAttributesOfTheWrongKindEndInFileErrors) {
  const auto dir = scratch_dir();
  const std::string sound = image_elements();
  std::vector<std::pair<std::string, std::string>> inputs;
  for (const auto& [e, value] : std::vector<std::pair<unsigned, unsigned>>{
           {0x0002, 1}, {0x0010, 2}, {0x0011, 2}, {0x0100, 16}, {0x0101, 16}, {0x0103, 1}}) {
    const std::string good = el(0x0028, e, "US", le16(value));
    const std::size_t at = sound.find(good);
    ASSERT_NE(at, std::string::npos) << std::hex << e;
    for (const auto& [what, bad] : std::vector<std::pair<std::string, std::string>>{
             {"DS", el(0x0028, e, "DS", "16")},
             {"FD", el(0x0028, e, "FD", std::string(8, '\0'))},
             {"SQ", el(0x0028, e, "SQ", item(""))},
             {"UT", el(0x0028, e, "UT", "sixteen ")},
             {"four bytes", el(0x0028, e, "US", le32(16))},
             {"six bytes", el(0x0028, e, "US", le16(16) + le32(16))}}) {
      std::string b = sound;
      b.replace(at, good.size(), bad);
      inputs.push_back({"(0028," + std::to_string(e) + ") as " + what, part10(b + pixels())});
    }
  }
  // A second finding: GDCM's decoder (the library itself) asserts SamplesPerPixel <= 4.
  const std::string one_sample = el(0x0028, 0x0002, "US", le16(1));
  for (unsigned spp : {0u, 2u, 3u, 5u, 0xffffu}) {
    std::string b = sound;
    b.replace(sound.find(one_sample), one_sample.size(), el(0x0028, 0x0002, "US", le16(spp)));
    inputs.push_back({"SamplesPerPixel " + std::to_string(spp), part10(b + pixels())});
  }
  expect_all_refused(inputs, dir);
}

// GDCM's decoder asserts, in the library, on a RecognitionCode (0008,0010) other than ACR-NEMA's
// (and on much else no check beforehand reaches): the pixels are decoded in a child process,
// and its abort is a FileError naming the file, in this process.
TEST(HostileDicom, AnAbortInGdcmsDecoderIsAFileError) {
  const auto dir = scratch_dir();
  const std::string file = dir + "/recognition.dcm";
  write_bytes(file, part10(el(0x0008, 0x0010, "SH", "NOT-ACR ") + image_elements() + pixels()));
  try {
    read_dicom_series(file);
    ADD_FAILURE() << "read";
  } catch (const FileError& e) {
    EXPECT_EQ(std::string(e.what()), file + ": the DICOM decoder (GDCM) failed on this image (corrupt or "
                                            "unsupported pixel data)");
  }
  // The same decoder still reads the sound file, and a series folder, in the child.
  write_bytes(dir + "/ok.dcm", part10(image_elements() + pixels()));
  EXPECT_EQ(read_dicom_series(dir + "/ok.dcm").values[2], 3.0f);
}
