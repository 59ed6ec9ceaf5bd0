// What every reader fuzz target shares (docs/reliability.md). The public readers take paths, so
// each input is written into a private temp folder (made once per process, under $TMPDIR or
// /dev/shm) and the reader is called on it. A sinew::Error is the expected answer to a bad
// file; anything else (a crash, an abort, an escaping std::exception, a sanitizer report, a
// volume whose values disagree with its dims) is a finding.
#pragma once
#include <sinew/error.h>
#include <sinew/io.h>

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace sinew_fuzz {

// Splits one input into files: header, then each data file. The separator is in the
// dictionaries so mutations can add and remove files.
constexpr std::string_view kFileSeparator = "\n--8<--\n";
constexpr std::size_t kMaxFiles = 8;

inline std::vector<std::string_view> split_files(const std::uint8_t* data, std::size_t size) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> parts;
  while (parts.size() + 1 < kMaxFiles) {
    const auto at = rest.find(kFileSeparator);
    if (at == std::string_view::npos) break;
    parts.push_back(rest.substr(0, at));
    rest.remove_prefix(at + kFileSeparator.size());
  }
  parts.push_back(rest);
  return parts;
}

// The process's own folder, removed at exit (a crashed run leaves it for the reproducer).
inline const std::string& work_dir() {
  static const std::string dir = [] {
    const char* base = std::getenv("TMPDIR");
    std::string root = base && *base ? base : (std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp");
    std::string templ = root + "/sinew-fuzz-XXXXXX";
    if (!mkdtemp(templ.data())) {
      std::perror("sinew fuzz: mkdtemp");
      std::abort();
    }
    static std::string keep = templ;
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(keep, ec);
    });
    return templ;
  }();
  return dir;
}

// The files of one input; all removed again when it goes, whatever the reader did.
class Files {
 public:
  Files() = default;
  Files(const Files&) = delete;
  Files& operator=(const Files&) = delete;
  ~Files() {
    std::error_code ec;
    for (auto it = made_.rbegin(); it != made_.rend(); ++it) std::filesystem::remove_all(*it, ec);
  }
  // Writes `bytes` to `name` (relative to the work folder) and returns its path.
  std::string put(const std::string& name, std::string_view bytes) {
    const std::string path = work_dir() + "/" + name;
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) {
      std::perror(("sinew fuzz: " + path).c_str());
      std::abort();
    }
    made_.push_back(path);
    if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) std::abort();
    if (std::fclose(f) != 0) std::abort();
    return path;
  }
  std::string folder(const std::string& name) {
    const std::string path = work_dir() + "/" + name;
    std::filesystem::create_directories(path);
    made_.push_back(path);
    return path;
  }

 private:
  std::vector<std::string> made_;
};

// What any volume a reader returns must satisfy.
inline void check_volume(const sinew::Volume& v) {
  for (auto d : v.dims)
    if (d <= 0 || d > sinew::kMaxVoxels) {
      std::fprintf(stderr, "sinew fuzz: reader returned dims %lld %lld %lld\n", (long long)v.dims[0],
                   (long long)v.dims[1], (long long)v.dims[2]);
      std::abort();
    }
  const double n = double(v.dims[0]) * double(v.dims[1]) * double(v.dims[2]);
  if (n > double(sinew::kMaxVoxels) || v.values.size() != v.voxel_count()) {
    std::fprintf(stderr, "sinew fuzz: reader returned %zu values for dims %lld %lld %lld\n", v.values.size(),
                 (long long)v.dims[0], (long long)v.dims[1], (long long)v.dims[2]);
    std::abort();
  }
}

// Runs one reader call: a sinew::Error is a clean refusal; everything else propagates (an
// uncaught exception aborts, and libFuzzer saves the input).
template <class Read>
void read_guarded(Read&& read) {
  try {
    check_volume(read());
  } catch (const sinew::Error&) {
  }
}

}  // namespace sinew_fuzz
