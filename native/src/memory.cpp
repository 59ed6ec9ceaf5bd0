// The process-wide memory limit of memory.h.
#include <sinew/error.h>
#include <sinew/memory.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include <sys/resource.h>
#include <unistd.h>

namespace sinew {

namespace {

std::atomic<std::size_t> g_override{0};

constexpr std::size_t kUnlimited = std::numeric_limits<std::size_t>::max();

// "4G", "512m", "123456", "1.5GiB" -> bytes; false when malformed or out of range.
bool parse_bytes(const std::string& text, std::size_t& out) {
  std::size_t i = 0;
  while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
  const std::size_t start = i;
  while (i < text.size() && (std::isdigit(static_cast<unsigned char>(text[i])) || text[i] == '.')) ++i;
  if (i == start) return false;
  const std::string number = text.substr(start, i - start);
  if (std::count(number.begin(), number.end(), '.') > 1 || number == ".") return false;
  double value = std::strtod(number.c_str(), nullptr);
  std::string unit;
  for (; i < text.size(); ++i)
    if (!std::isspace(static_cast<unsigned char>(text[i])))
      unit += static_cast<char>(std::toupper(static_cast<unsigned char>(text[i])));
  double scale = 1;
  if (unit.empty() || unit == "B")
    scale = 1;
  else if (unit == "K" || unit == "KB" || unit == "KIB")
    scale = 1024.0;
  else if (unit == "M" || unit == "MB" || unit == "MIB")
    scale = 1024.0 * 1024;
  else if (unit == "G" || unit == "GB" || unit == "GIB")
    scale = 1024.0 * 1024 * 1024;
  else if (unit == "T" || unit == "TB" || unit == "TIB")
    scale = 1024.0 * 1024 * 1024 * 1024;
  else
    return false;
  value *= scale;
  if (!(value >= 1) || value >= 1.8e19) return false;
  out = static_cast<std::size_t>(value);
  return true;
}

// memory.max of this process's cgroup (v2), when one is set.
std::size_t cgroup_limit() {
  std::ifstream cg("/proc/self/cgroup");
  std::string line, rel;
  while (std::getline(cg, line))
    if (line.rfind("0::", 0) == 0) rel = line.substr(3);
  if (rel.empty()) return kUnlimited;
  std::ifstream f("/sys/fs/cgroup" + (rel == "/" ? std::string() : rel) + "/memory.max");
  std::string value;
  if (!(f >> value) || value == "max") return kUnlimited;
  std::size_t bytes = 0;
  return parse_bytes(value, bytes) ? bytes : kUnlimited;
}

std::string gib(std::size_t bytes) {
  char buf[64];
  if (bytes == kUnlimited) return "more than the address space";
  if (bytes >= (std::size_t(1) << 30))
    std::snprintf(buf, sizeof buf, "%.1f GiB", double(bytes) / double(std::size_t(1) << 30));
  else
    std::snprintf(buf, sizeof buf, "%.1f MiB", double(bytes) / double(std::size_t(1) << 20));
  return buf;
}

}  // namespace

std::size_t machine_memory_limit() {
  static const std::size_t limit = [] {
    std::size_t m = kUnlimited;
    const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
    if (pages > 0 && page > 0) m = std::size_t(pages) * std::size_t(page);
    rlimit rl{};
    if (getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY)
      m = std::min<std::size_t>(m, rl.rlim_cur);
    m = std::min(m, cgroup_limit());
    if (m == kUnlimited) m = std::size_t(8) << 30;  // nothing known: assume a modest machine
    return m / 2;
  }();
  return limit;
}

std::size_t memory_limit() {
  if (const std::size_t o = g_override.load(std::memory_order_relaxed)) return o;
  if (const char* env = std::getenv("SINEW_MEMORY_LIMIT")) {
    std::size_t bytes = 0;
    if (!parse_bytes(env, bytes))
      throw Error(std::string("SINEW_MEMORY_LIMIT='") + env +
                  "' is not a byte count (a number of bytes, or with a K, M, G or T suffix, e.g. 4G)");
    return bytes;
  }
  return machine_memory_limit();
}

void set_memory_limit(std::size_t bytes) { g_override.store(bytes, std::memory_order_relaxed); }

void check_allocation(std::size_t bytes, const std::string& what, const std::string& path) {
  const std::size_t limit = memory_limit();
  if (bytes <= limit) return;
  const char* source = g_override.load(std::memory_order_relaxed) ? "set by set_memory_limit"
                       : std::getenv("SINEW_MEMORY_LIMIT")        ? "set by SINEW_MEMORY_LIMIT"
                                                                  : "half of this machine's memory; "
                                                                    "SINEW_MEMORY_LIMIT raises it";
  const std::string problem = "not enough memory " + std::string(path.empty() ? "for " : "to read ") + what +
                              ": it needs " + gib(bytes) + ", more than the memory limit of " + gib(limit) +
                              " (" + source + ")";
  if (path.empty()) throw Error(problem);
  throw FileError(path, problem);
}

}  // namespace sinew
