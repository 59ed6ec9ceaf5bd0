#include "io_detail.h"

#include <sinew/error.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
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
  if (offset + length > size)
    throw FileError(path, "file is truncated: needs " + std::to_string(offset + length) +
                              " bytes, has " + std::to_string(size));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot open for reading");
  std::string data(static_cast<std::size_t>(length), '\0');
  in.seekg(offset);
  in.read(data.data(), length);
  if (in.gcount() != length) throw FileError(path, "read failed");
  return data;
}

std::string inflate(const std::string& compressed, std::size_t expected, const std::string& path) {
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
  if (expected > kMaxDeflateRatio * compressed_size)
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

void write_atomically(const std::string& path,
                      const std::function<void(const std::string&)>& writer) {
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  try {
    writer(tmp);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw FileError(path, "cannot move the written file into place: " + ec.message());
  }
}

std::vector<double> parse_numbers(const std::string& path, const std::string& field,
                                  const std::string& text) {
  std::vector<double> out;
  std::istringstream in(text);
  std::string tok;
  while (in >> tok) {
    try {
      std::size_t used = 0;
      out.push_back(std::stod(tok, &used));
      if (used != tok.size()) throw std::invalid_argument(tok);
    } catch (const std::exception&) {
      throw FileError(path, "field '" + field + "' has a bad number '" + tok + "'");
    }
  }
  return out;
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
