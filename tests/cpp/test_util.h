#pragma once
// Small helpers for the C++ tests: a scratch folder per test and file writing.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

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

inline std::string shared_data(const std::string& rel) { return std::string(SINEW_SHARED_DATA) + "/" + rel; }

}  // namespace sinew::test
