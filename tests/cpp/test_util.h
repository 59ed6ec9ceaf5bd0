#pragma once
// Small helpers for the C++ tests: a scratch folder per test and file writing.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/resource.h>

namespace sinew::test {

inline std::string scratch_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  auto dir = std::filesystem::temp_directory_path() /
             ("sinew_test_" + std::string(info->test_suite_name()) + "_" + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// AddressSanitizer reserves terabytes of address space for its shadow memory, so under it no
// address-space limit (RLIMIT_AS) leaves a process room to run.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif
#else
inline constexpr bool kAddressSanitizer = false;
#endif

// Limits this process's address space as a batch system does; not under AddressSanitizer,
// whose own allocator reports what would exceed it.
inline void limit_address_space(std::size_t bytes) {
  if (kAddressSanitizer) return;
  const rlimit rl{bytes, bytes};
  setrlimit(RLIMIT_AS, &rl);
}

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline std::string shared_data(const std::string& rel) { return std::string(SINEW_SHARED_DATA) + "/" + rel; }

}  // namespace sinew::test
