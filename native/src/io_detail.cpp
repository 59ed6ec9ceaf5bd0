#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/memory.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace sinew::detail {

namespace fs = std::filesystem;

std::int64_t file_size(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw FileError(path, "file not found");
  if (fs::is_directory(path, ec)) throw FileError(path, "is a folder, not a file");
  auto n = fs::file_size(path, ec);
  if (ec) throw FileError(path, "cannot read file size: " + ec.message());
  return static_cast<std::int64_t>(n);
}

std::string read_file(const std::string& path, std::int64_t offset, std::int64_t length) {
  const std::int64_t size = file_size(path);
  if (offset < 0 || offset > size)
    throw FileError(path, "data offset " + std::to_string(offset) + " lies beyond the file's " +
                              std::to_string(size) + " bytes");
  if (length < 0) length = size - offset;
  if (length > size - offset)
    throw FileError(path, "file is truncated: needs " + std::to_string(offset + length) +
                              " bytes, has " + std::to_string(size));
  check_allocation(static_cast<std::size_t>(length), "the file's data", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot open for reading");
  std::string data(static_cast<std::size_t>(length), '\0');
  in.seekg(offset);
  in.read(data.data(), length);
  if (in.gcount() != length) throw FileError(path, "read failed");
  return data;
}

std::string inflate(const std::string& compressed, std::size_t expected, const std::string& path) {
  check_allocation(expected, "the decompressed data", path);
  std::string out(expected, '\0');
  z_stream zs{};
  // 15 + 32: accept both gzip and zlib headers.
  if (inflateInit2(&zs, 15 + 32) != Z_OK) throw FileError(path, "zlib initialisation failed");
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  std::size_t in_left = compressed.size();
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  std::size_t out_left = expected;
  int rc = Z_OK;
  // zlib counts in uInt; feed and drain in chunks so files over 4 GiB work.
  constexpr std::size_t kChunk = 1u << 30;
  while (out_left > 0) {
    if (zs.avail_in == 0 && in_left > 0) {
      zs.avail_in = static_cast<uInt>(std::min(in_left, kChunk));
      in_left -= zs.avail_in;
    }
    zs.avail_out = static_cast<uInt>(std::min(out_left, kChunk));
    const uInt before = zs.avail_out;
    rc = ::inflate(&zs, Z_NO_FLUSH);
    out_left -= before - zs.avail_out;
    if (rc == Z_STREAM_END) {
      // Concatenated gzip members are legal: keep going if input remains.
      if (zs.avail_in == 0 && in_left == 0) break;
      if (inflateReset(&zs) != Z_OK) break;
      continue;
    }
    if (rc != Z_OK && !(rc == Z_BUF_ERROR && zs.avail_in == 0 && in_left == 0)) {
      inflateEnd(&zs);
      throw FileError(path, std::string("compressed data is corrupt (") +
                                (zs.msg ? zs.msg : "zlib error") + ")");
    }
    if (zs.avail_in == 0 && in_left == 0 && before == zs.avail_out) break;  // no progress
  }
  inflateEnd(&zs);
  if (out_left != 0)
    throw FileError(path, "compressed data is truncated: expected " + std::to_string(expected) +
                              " bytes, got " + std::to_string(expected - out_left));
  return out;
}

void check_inflatable(const std::string& path, std::int64_t compressed_size, std::int64_t expected) {
  constexpr std::int64_t kMaxDeflateRatio = 1032;
  if (compressed_size < 0 || expected / kMaxDeflateRatio > compressed_size)
    throw FileError(path, "compressed data is truncated: " + std::to_string(compressed_size) +
                              " compressed bytes cannot hold the " + std::to_string(expected) +
                              " bytes the header needs");
}

namespace {
template <typename T>
void decode_as(const char* bytes, std::size_t count, bool swap, float* out) {
  for (std::size_t i = 0; i < count; ++i) {
    unsigned char buf[sizeof(T)];
    std::memcpy(buf, bytes + i * sizeof(T), sizeof(T));
    if (swap) std::reverse(buf, buf + sizeof(T));
    T v;
    std::memcpy(&v, buf, sizeof(T));
    out[i] = static_cast<float>(v);
  }
}
}  // namespace

void decode_samples(const char* bytes, std::size_t count, ValueType type, bool big_endian,
                    float* out) {
  const bool swap = big_endian != (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__);
  switch (type) {
    case ValueType::Int8: return decode_as<std::int8_t>(bytes, count, false, out);
    case ValueType::UInt8: return decode_as<std::uint8_t>(bytes, count, false, out);
    case ValueType::Int16: return decode_as<std::int16_t>(bytes, count, swap, out);
    case ValueType::UInt16: return decode_as<std::uint16_t>(bytes, count, swap, out);
    case ValueType::Int32: return decode_as<std::int32_t>(bytes, count, swap, out);
    case ValueType::UInt32: return decode_as<std::uint32_t>(bytes, count, swap, out);
    case ValueType::Int64: return decode_as<std::int64_t>(bytes, count, swap, out);
    case ValueType::UInt64: return decode_as<std::uint64_t>(bytes, count, swap, out);
    case ValueType::Float32: return decode_as<float>(bytes, count, swap, out);
    case ValueType::Float64: return decode_as<double>(bytes, count, swap, out);
  }
}

namespace {

std::string errno_text(int e) { return std::strerror(e); }

// Temp paths being written by this process: a second writer of the same target in another
// thread gets its own name.
std::mutex g_temp_mutex;
std::set<std::string> g_temp_in_use;

std::string claim_temp_name(const std::string& path) {
  const std::string pid = std::to_string(::getpid());
  std::lock_guard<std::mutex> lock(g_temp_mutex);
  std::string tmp = path + ".tmp" + pid;
  for (int n = 1; g_temp_in_use.count(tmp); ++n) tmp = path + "." + std::to_string(n) + ".tmp" + pid;
  g_temp_in_use.insert(tmp);
  return tmp;
}

void release_temp_name(const std::string& tmp) {
  std::lock_guard<std::mutex> lock(g_temp_mutex);
  g_temp_in_use.erase(tmp);
}

// Makes a rename durable; a failure here leaves a complete file, so it is not an error.
void sync_directory(const fs::path& dir) {
  const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

void sync_file(const std::string& file, const std::string& blame) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw FileError(blame, "cannot reopen the written file to flush it: " + errno_text(errno));
  int rc = ::fsync(fd);
  const int e = errno;
  ::close(fd);
  if (rc != 0 && e != EINVAL && e != EROFS)  // EINVAL/EROFS: a special file that cannot sync
    throw FileError(blame, "write failed while flushing to disk: " + errno_text(e));
}

void write_atomically(const std::string& path,
                      const std::function<void(const std::string&)>& writer) {
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  if (fs::is_directory(target, ec)) throw FileError(path, "is a folder, not a file");
  const std::string tmp = claim_temp_name(path);
  struct Release {
    std::string name;
    ~Release() { release_temp_name(name); }
  } release{tmp};
  try {
    writer(tmp);
    sync_file(tmp, path);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw FileError(path, "cannot move the written file into place: " + ec.message());
  }
  sync_directory(target.parent_path());
}

CheckedFileBuf::CheckedFileBuf(const std::string& file, const std::string& blame)
    : blame_(blame), buffer_(std::size_t(1) << 16) {
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd_ < 0) throw FileError(blame, "cannot open for writing: " + errno_text(errno));
  setp(buffer_.data(), buffer_.data() + buffer_.size());
}

CheckedFileBuf::~CheckedFileBuf() {
  if (fd_ >= 0) ::close(fd_);
}

bool CheckedFileBuf::write_all(const char* p, std::size_t n) {
  if (error_) return false;
  while (n > 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      error_ = errno;
      return false;
    }
    if (w == 0) {
      error_ = EIO;
      return false;
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

bool CheckedFileBuf::flush_buffer() {
  const std::size_t n = static_cast<std::size_t>(pptr() - pbase());
  setp(buffer_.data(), buffer_.data() + buffer_.size());
  return n == 0 ? error_ == 0 : write_all(buffer_.data(), n);
}

CheckedFileBuf::int_type CheckedFileBuf::overflow(int_type c) {
  if (!flush_buffer()) return traits_type::eof();
  if (traits_type::eq_int_type(c, traits_type::eof())) return traits_type::not_eof(c);
  *pptr() = traits_type::to_char_type(c);
  pbump(1);
  return c;
}

std::streamsize CheckedFileBuf::xsputn(const char* s, std::streamsize n) {
  if (error_) return 0;
  if (n <= epptr() - pptr()) {
    std::memcpy(pptr(), s, static_cast<std::size_t>(n));
    pbump(static_cast<int>(n));
    return n;
  }
  if (!flush_buffer()) return 0;
  if (static_cast<std::size_t>(n) >= buffer_.size()) return write_all(s, static_cast<std::size_t>(n)) ? n : 0;
  std::memcpy(pptr(), s, static_cast<std::size_t>(n));
  pbump(static_cast<int>(n));
  return n;
}

int CheckedFileBuf::sync() { return flush_buffer() ? 0 : -1; }

CheckedFileBuf::pos_type CheckedFileBuf::seekoff(off_type off, std::ios_base::seekdir dir,
                                                 std::ios_base::openmode which) {
  if (!(which & std::ios_base::out) || !flush_buffer()) return pos_type(off_type(-1));
  const int whence = dir == std::ios_base::beg ? SEEK_SET : dir == std::ios_base::cur ? SEEK_CUR : SEEK_END;
  const off_t r = ::lseek(fd_, static_cast<off_t>(off), whence);
  if (r < 0) {
    error_ = errno;
    return pos_type(off_type(-1));
  }
  return pos_type(static_cast<off_type>(r));
}

CheckedFileBuf::pos_type CheckedFileBuf::seekpos(pos_type pos, std::ios_base::openmode which) {
  return seekoff(off_type(pos), std::ios_base::beg, which);
}

void CheckedFileBuf::close() {
  if (fd_ < 0) return;
  flush_buffer();
  if (!error_ && ::fsync(fd_) != 0 && errno != EINVAL && errno != EROFS) error_ = errno;
  if (::close(fd_) != 0 && !error_) error_ = errno;
  fd_ = -1;
  if (error_) throw FileError(blame_, "write failed: " + errno_text(error_) + " (the disk may be full)");
}

namespace {

// One number token; false unless it is all number. Locale-independent (Blender may set one
// with a decimal comma), a leading '+' allowed.
bool to_double(const std::string& tok, double& v) {
  const char* b = tok.data();
  const char* e = tok.data() + tok.size();
  if (b != e && *b == '+') ++b;
  if (b == e || *b == '+') return false;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

std::string field_prefix(const std::string& field) { return field + ": "; }

}  // namespace

std::string show_number(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string excerpt(const std::string& text, std::size_t max) {
  return text.size() <= max ? text : text.substr(0, max) + "...";
}

std::vector<double> parse_numbers(const std::string& path, const std::string& field,
                                  const std::string& text) {
  std::vector<double> out;
  std::istringstream in(text);
  std::string tok;
  while (in >> tok) {
    double v = 0;
    if (!to_double(tok, v))
      throw FileError(path, field_prefix(field) + "'" + excerpt(tok, 40) + "' is not a number");
    out.push_back(v);
  }
  return out;
}

std::vector<double> parse_finite(const std::string& path, const std::string& field, const std::string& text) {
  auto v = parse_numbers(path, field, text);
  for (double x : v)
    if (!std::isfinite(x))
      throw FileError(path, field_prefix(field) + show_number(x) + " is not a finite number");
  return v;
}

std::int64_t parse_integer(const std::string& path, const std::string& field, const std::string& text,
                           std::int64_t lo, std::int64_t hi) {
  const std::string t = trim(text);
  const char* b = t.data();
  const char* e = t.data() + t.size();
  if (b != e && *b == '+') ++b;
  std::int64_t v = 0;
  const auto r = std::from_chars(b, e, v);
  if (b == e || r.ptr != e || (r.ec != std::errc() && r.ec != std::errc::result_out_of_range))
    throw FileError(path, field_prefix(field) + "'" + excerpt(t, 40) + "' is not a whole number");
  if (r.ec == std::errc::result_out_of_range || v < lo || v > hi)
    throw FileError(path, field_prefix(field) + excerpt(t, 40) + " is out of range (" + std::to_string(lo) +
                              " to " + std::to_string(hi) + ")");
  return v;
}

std::int64_t whole_number(const std::string& path, const std::string& field, double value, std::int64_t lo,
                          std::int64_t hi, const std::string& unit) {
  const std::string of = unit.empty() ? "" : " of " + unit;
  if (!std::isfinite(value) || value != std::floor(value))
    throw FileError(path, field_prefix(field) + show_number(value) + " is not a whole number" + of);
  // Compare as doubles first: casting a double outside int64's range is undefined.
  if (value < static_cast<double>(lo) || value > static_cast<double>(hi) ||
      static_cast<std::int64_t>(value) < lo || static_cast<std::int64_t>(value) > hi)
    throw FileError(path, field_prefix(field) + show_number(value) + " is out of range (" +
                              std::to_string(lo) + " to " + std::to_string(hi) +
                              (unit.empty() ? "" : " " + unit) + ")");
  return static_cast<std::int64_t>(value);
}

std::int64_t whole_dimension(const std::string& path, const std::string& field, double value) {
  if (!std::isfinite(value) || value != std::floor(value))
    throw FileError(path, field_prefix(field) + show_number(value) + " is not a whole number of voxels");
  if (value < 1)
    throw FileError(path, field_prefix(field) + "dimensions must be positive, got " + show_number(value));
  if (value > static_cast<double>(kMaxVoxels))
    throw FileError(path, field_prefix(field) + show_number(value) + " voxels exceed the limit of " +
                              std::to_string(kMaxVoxels) + " voxels");
  return static_cast<std::int64_t>(value);
}

std::int64_t checked_mul(const std::string& path, std::int64_t a, std::int64_t b, const char* what) {
  std::int64_t r = 0;
  if (a < 0 || b < 0 || __builtin_mul_overflow(a, b, &r))
    throw FileError(path,
                    std::string(what) + " overflows (" + std::to_string(a) + " x " + std::to_string(b) + ")");
  return r;
}

std::int64_t checked_add(const std::string& path, std::int64_t a, std::int64_t b, const char* what) {
  std::int64_t r = 0;
  if (a < 0 || b < 0 || __builtin_add_overflow(a, b, &r))
    throw FileError(path,
                    std::string(what) + " overflows (" + std::to_string(a) + " + " + std::to_string(b) + ")");
  return r;
}

void check_volume_memory(const std::string& path, const std::array<std::int64_t, 3>& dims,
                         std::int64_t decode_bytes) {
  check_dims(path, dims);
  const std::int64_t voxels =
      checked_mul(path, checked_mul(path, dims[0], dims[1], "the voxel count"), dims[2], "the voxel count");
  const std::int64_t bytes = checked_add(path, checked_mul(path, voxels, 4, "the volume's size"),
                                         std::max<std::int64_t>(decode_bytes, 0), "the memory needed");
  check_allocation(static_cast<std::size_t>(bytes),
                   "the " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" +
                       std::to_string(dims[2]) + " volume",
                   path);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string dirname(const std::string& path) { return fs::path(path).parent_path().string(); }

std::string join_path(const std::string& dir, const std::string& name) {
  if (fs::path(name).is_absolute() || dir.empty()) return name;
  return (fs::path(dir) / name).string();
}

}  // namespace sinew::detail
