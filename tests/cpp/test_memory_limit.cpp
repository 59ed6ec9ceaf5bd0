// The process-wide memory limit (memory.h): readers refuse, before allocating, a volume that
// needs more than the limit, and running out of memory anyway is a FileError, not an abort.
#include "sample_bytes.h"
#include "test_util.h"

#include <sinew/error.h>
#include <sinew/harmonic.h>
#include <sinew/io.h>
#include <sinew/memory.h>
#include <sinew/region_merging.h>

#include <cstdlib>
#include <filesystem>
#include <functional>

#include <unistd.h>

using namespace sinew;
using namespace sinew::test;

namespace {

// Restores the default limit when a test ends, whatever it set.
struct LimitGuard {
  ~LimitGuard() {
    set_memory_limit(0);
    unsetenv("SINEW_MEMORY_LIMIT");
  }
};

// Reads `path` with 1 GiB of address space and a memory limit far above it, then prints what
// happened and exits.
[[noreturn]] void read_with_little_memory(const std::string& path) {
  limit_address_space(std::size_t(1) << 30);
  set_memory_limit(std::size_t(64) << 30);  // the check passes; the allocation cannot
  try {
    read_nrrd(path);
    std::fprintf(stderr, "read\n");
  } catch (const FileError& e) {
    std::fprintf(stderr, "%s\n", e.what());
  }
  std::exit(0);
}

}  // namespace

TEST(MemoryLimit, DefaultIsHalfTheMachineAndCanBeSet) {
  LimitGuard guard;
  unsetenv("SINEW_MEMORY_LIMIT");
  const std::size_t phys = std::size_t(sysconf(_SC_PHYS_PAGES)) * std::size_t(sysconf(_SC_PAGESIZE));
  EXPECT_GT(machine_memory_limit(), 0u);
  EXPECT_LE(machine_memory_limit(), phys / 2);
  EXPECT_EQ(memory_limit(), machine_memory_limit());
  set_memory_limit(12345);
  EXPECT_EQ(memory_limit(), 12345u);
  set_memory_limit(0);
  EXPECT_EQ(memory_limit(), machine_memory_limit());
}

TEST(MemoryLimit, EnvironmentVariableTakesBytesOrSuffixes) {
  LimitGuard guard;
  const std::pair<const char*, std::size_t> cases[] = {{"1000", 1000},
                                                       {"64K", 64u << 10},
                                                       {"512m", 512u << 20},
                                                       {"4G", std::size_t(4) << 30},
                                                       {"2GiB", std::size_t(2) << 30},
                                                       {"1.5G", std::size_t(3) << 29},
                                                       {" 8 MB ", 8u << 20},
                                                       {"1T", std::size_t(1) << 40}};
  for (const auto& [text, bytes] : cases) {
    setenv("SINEW_MEMORY_LIMIT", text, 1);
    EXPECT_EQ(memory_limit(), bytes) << text;
  }
  for (const char* bad : {"", "abc", "4X", "-1", "0", "1..5G", "1e30"}) {
    setenv("SINEW_MEMORY_LIMIT", bad, 1);
    try {
      memory_limit();
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("SINEW_MEMORY_LIMIT"), std::string::npos) << e.what();
    }
  }
  // set_memory_limit wins over the environment.
  setenv("SINEW_MEMORY_LIMIT", "1G", 1);
  set_memory_limit(777);
  EXPECT_EQ(memory_limit(), 777u);
}

TEST(MemoryLimit, CheckAllocationNamesWhatAndWhere) {
  LimitGuard guard;
  set_memory_limit(1 << 20);
  EXPECT_NO_THROW(check_allocation(1 << 20, "a buffer"));
  try {
    check_allocation(std::size_t(3) << 30, "the 1024x1024x768 volume", "/data/ct.nrrd");
    ADD_FAILURE();
  } catch (const FileError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/data/ct.nrrd: not enough memory to read the 1024x1024x768 volume: it needs 3.0 GiB, "
                     "more than the memory limit of 1.0 MiB (set by set_memory_limit)"),
              std::string::npos)
        << m;
  }
  try {
    check_allocation(std::size_t(5) << 20, "the label volume");
    ADD_FAILURE();
  } catch (const FileError&) {
    ADD_FAILURE() << "no path: an Error, not a FileError";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not enough memory for the label volume"), std::string::npos)
        << e.what();
  }
}

// Every reader asks before it allocates the volume.
TEST(MemoryLimit, ReadersRefuseVolumesAboveTheLimit) {
  LimitGuard guard;
  const auto dir = scratch_dir();
  const std::string data = encode<std::int16_t>(64 * 64 * 64, 0, false);  // 1 MiB of float32 when read
  write_bytes(
      dir + "/v.nrrd",
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 64\nendian: little\nencoding: raw\n\n" + data);
  write_bytes(dir + "/v.raw", data);
  write_bytes(dir + "/v.mhd",
              "NDims = 3\nDimSize = 64 64 64\nElementType = MET_SHORT\nElementDataFile = v.raw\n");
  std::string nii(348, '\0');
  poke<std::int32_t>(nii, 0, 348, false);
  const std::int16_t dim[8] = {3, 64, 64, 64, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) poke(nii, 40 + 2 * i, dim[i], false);
  poke<std::int16_t>(nii, 70, 4, false);
  poke<std::int16_t>(nii, 72, 16, false);
  for (int i = 0; i < 8; ++i) poke(nii, 76 + 4 * i, 1.0f, false);
  poke(nii, 108, 352.0f, false);
  nii.replace(344, 3, "n+1");
  write_bytes(dir + "/v.nii", nii + std::string(4, '\0') + data);
  std::string slc = "11111\n64 64 64\n8\n1 1 1\n1\n2\n0\n0\n0 0 X" + std::string(64 * 64 * 64, '\1');
  write_bytes(dir + "/v.slc", slc);
  Volume small({64, 64, 64}, 1.0f);
  write_vdb(dir + "/v.vdb", {{"ct", &small, 0.0f}});
  RawLayout layout;
  layout.dims = {64, 64, 64};
  const std::vector<std::pair<std::string, std::function<Volume(const std::string&)>>> readers = {
      {"v.nrrd", read_nrrd},
      {"v.mhd", read_metaimage},
      {"v.nii", read_nifti},
      {"v.slc", read_slc},
      {"v.vdb", [](const std::string& p) { return read_vdb(p); }},
      {"v.raw", [&](const std::string& p) { return read_raw(p, layout); }}};
  for (const auto& [name, read] : readers) {
    set_memory_limit(0);
    EXPECT_EQ(read(dir + "/" + name).voxel_count(), 64u * 64 * 64) << name;
    set_memory_limit(512 << 10);
    expect_file_error(read, dir + "/" + name, "not enough memory to read");
  }
  // DICOM: a real slice of 512 x 512.
  set_memory_limit(512 << 10);
  expect_file_error(read_dicom_series, shared_data("vhf_lower_limb/dicom_sample/vhf.481.dcm"),
                    "not enough memory to read");
}

// The stages that allocate in proportion to their input ask first as well: region merging
// (about 14 B per voxel) and the harmonic classifier's graph (quadratic when dense).
TEST(MemoryLimit, StagesRefuseWorkAboveTheLimit) {
  LimitGuard guard;
  Volume v({64, 64, 64}, 0.0f);
  for (std::size_t i = 0; i < v.values.size(); ++i) v.values[i] = float(i % 7);
  const std::vector<Seed> seeds{{0, 1}, {std::int64_t(v.values.size()) - 1, 2}};
  EXPECT_NO_THROW(RegionMerging(v).run(seeds));  // 262,144 voxels: 3 MiB for the run
  set_memory_limit(2 << 20);
  const RegionMerging rm(v);  // the levels (0.5 MiB) still fit
  const auto refused = [](const std::function<void()>& f, const std::string& words) {
    try {
      f();
      ADD_FAILURE() << "not refused: " << words;
    } catch (const FileError& e) {
      ADD_FAILURE() << "a stage's refusal names no file: " << e.what();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  refused([&] { rm.run(seeds); }, "not enough memory for region merging of 262144 voxels");
  set_memory_limit(256 << 10);
  refused([&] { RegionMerging{v}; }, "not enough memory for region merging's scalar and gradient levels");

  // 900 samples: the complete graph needs 22.7 MB, the kNN graph 0.4 MB.
  set_memory_limit(0);
  Eigen::MatrixXd labeled(2, 3), unlabeled = Eigen::MatrixXd::Random(898, 3).cwiseAbs();
  labeled << 0, 0, 0, 1, 1, 1;
  HarmonicParams dense;
  EXPECT_TRUE(harmonic_classify(labeled, {1, 2}, unlabeled, dense).dense);
  set_memory_limit(8 << 20);
  refused([&] { harmonic_classify(labeled, {1, 2}, unlabeled, dense); },
          "not enough memory for the harmonic classifier's graph of 900 samples");
  HarmonicParams sparse;
  sparse.dense_max = 100;
  EXPECT_FALSE(harmonic_classify(labeled, {1, 2}, unlabeled, sparse).dense);
}

// A process whose address space is limited (RLIMIT_AS, as a batch system sets it) and whose
// limit is set above what it has: the allocation fails, and the reader says so.
TEST(MemoryLimit, RunningOutOfMemoryIsAFileError) {
  if (kAddressSanitizer) GTEST_SKIP() << "AddressSanitizer cannot run under an address-space limit";
  const auto dir = scratch_dir();
  const std::string path = dir + "/big.nrrd";
  {
    const std::string header =
        "NRRD0004\ntype: short\ndimension: 3\nsizes: 1024 1024 512\nendian: little\nencoding: raw\n\n";
    write_bytes(path, header);
    std::filesystem::resize_file(path, header.size() + std::size_t(1024) * 1024 * 512 * 2);  // sparse, 1 GiB
  }
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(read_with_little_memory(path), ::testing::ExitedWithCode(0),
              "big.nrrd: not enough memory to read the file");
}
