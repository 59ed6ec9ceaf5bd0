// Writes that fail (issue 10, item 6): on a full disk the VDB writer renamed its truncated temp
// file over the good one and reported success. Every write is now checked, the temp file is
// flushed before the rename, and a failed write leaves the old file as it was, with no temp
// file behind.
#include "test_util.h"

#include "../../native/src/io_detail.h"
#include "../../native/src/vdb_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/resource.h>

using namespace sinew;
using namespace sinew::test;
namespace fs = std::filesystem;

namespace {


std::vector<std::string> names_in(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

Volume noisy(int n) {
  Volume v({n, n, n});
  std::uint32_t s = 1;
  for (float& x : v.values) x = float((s = s * 1664525u + 1013904223u) >> 8);  // incompressible
  return v;
}

// Writes a 1 MiB volume over dir's ct.vdb and ct.nrrd with files limited to 64 KiB; exits 0 when
// both writes failed with "write failed".
[[noreturn]] void write_past_a_size_limit(const std::string& dir) {
  std::signal(SIGXFSZ, SIG_IGN);  // then write() fails with EFBIG instead of killing
  const Volume big = noisy(64);   // 1 MiB of values that do not compress
  rlimit rl{64 << 10, 64 << 10};
  setrlimit(RLIMIT_FSIZE, &rl);
  int ok = 0;
  try {
    write_vdb(dir + "/ct.vdb", {{"ct", &big, -1.0f}});
  } catch (const FileError& e) {
    ok += std::string(e.what()).find("write failed") != std::string::npos;
    std::fprintf(stderr, "%s\n", e.what());
  }
  try {
    write_nrrd(dir + "/ct.nrrd", big);
  } catch (const FileError& e) {
    ok += std::string(e.what()).find("write failed") != std::string::npos;
    std::fprintf(stderr, "%s\n", e.what());
  }
  std::exit(ok == 2 ? 0 : 1);
}

}  // namespace

TEST(AtomicWrite, AThrowingWriterLeavesTheOldFileAndNoTempFile) {
  const auto dir = scratch_dir();
  const std::string path = dir + "/out.dat";
  write_bytes(path, "the good old content");
  EXPECT_THROW(detail::write_atomically(path,
                                        [](const std::string& tmp) {
                                          write_bytes(tmp, "half of the new");
                                          throw FileError(tmp, "write failed (disk full?)");
                                        }),
               FileError);
  EXPECT_EQ(slurp(path), "the good old content");
  EXPECT_EQ(names_in(dir), std::vector<std::string>{"out.dat"});
  // A writer that succeeds replaces it, and leaves nothing else.
  detail::write_atomically(path, [](const std::string& tmp) { write_bytes(tmp, "new"); });
  EXPECT_EQ(slurp(path), "new");
  EXPECT_EQ(names_in(dir), std::vector<std::string>{"out.dat"});
  // A folder in the way is refused before anything is written.
  fs::create_directories(dir + "/folder.vdb");
  EXPECT_THROW(
      detail::write_atomically(dir + "/folder.vdb", [](const std::string& tmp) { write_bytes(tmp, "x"); }),
      FileError);
}

// /dev/full fails every write with ENOSPC, as a full disk does.
TEST(AtomicWrite, WriteErrorsAreNoticedOnAFullDevice) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  detail::CheckedFileBuf buf("/dev/full", "ct.vdb");
  std::ostream os(&buf);
  os << std::string(1 << 20, 'x');
  try {
    buf.close();
    ADD_FAILURE() << "a write to /dev/full went unnoticed";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("ct.vdb: write failed: No space left on device"), std::string::npos)
        << e.what();
  }
  // The VDB writer through it.
  detail::init_openvdb();
  Volume v({8, 8, 8}, 1.0f);
  openvdb::GridPtrVec grids{detail::dense_to_grid({"ct", &v, 0.0f})};
  try {
    detail::write_grids_to("/dev/full", "ct.vdb", grids, openvdb::MetaMap());
    ADD_FAILURE() << "a VDB write to /dev/full went unnoticed";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("No space left on device"), std::string::npos) << e.what();
  }
}

// A file size limit (RLIMIT_FSIZE) makes writes past it fail with EFBIG, like a disk that fills
// up while the file is written: write_vdb and write_nrrd must fail and keep the old file.
TEST(AtomicWrite, AFullDiskKeepsTheOldFile) {
  const auto dir = scratch_dir();
  const Volume old_volume = noisy(8);
  write_vdb(dir + "/ct.vdb", {{"ct", &old_volume, -1.0f}});
  write_nrrd(dir + "/ct.nrrd", old_volume);
  const std::string old_vdb = slurp(dir + "/ct.vdb"), old_nrrd = slurp(dir + "/ct.nrrd");
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(write_past_a_size_limit(dir), ::testing::ExitedWithCode(0), "ct.vdb: write failed");
  // (The death test's child ran this test's first lines again, so it wrote the same old
  // volume again before its failing writes: the VDB, with its random UUID, is compared by value.)
  EXPECT_EQ(slurp(dir + "/ct.nrrd"), old_nrrd);
  EXPECT_EQ(names_in(dir), (std::vector<std::string>{"ct.nrrd", "ct.vdb"}));
  const Volume kept = read_vdb(dir + "/ct.vdb");
  EXPECT_EQ(kept.dims, old_volume.dims);
  EXPECT_EQ(kept.values, old_volume.values);
  EXPECT_EQ(old_vdb.size(), slurp(dir + "/ct.vdb").size());
}

// Two writers of one path in one process do not share a temp file.
TEST(AtomicWrite, ConcurrentWritersOfOnePathUseTheirOwnTempFiles) {
  const auto dir = scratch_dir();
  const std::string path = dir + "/same.vdb";
  std::vector<std::string> temps;
  detail::write_atomically(path, [&](const std::string& tmp1) {
    temps.push_back(tmp1);
    detail::write_atomically(path, [&](const std::string& tmp2) {
      temps.push_back(tmp2);
      write_bytes(tmp2, "inner");
    });
    write_bytes(tmp1, "outer");
  });
  ASSERT_EQ(temps.size(), 2u);
  EXPECT_NE(temps[0], temps[1]);
  EXPECT_EQ(temps[0], path + ".tmp" + std::to_string(::getpid()));  // the name stale-file cleanup knows
  EXPECT_EQ(slurp(path), "outer");
  EXPECT_EQ(names_in(dir), std::vector<std::string>{"same.vdb"});
}
