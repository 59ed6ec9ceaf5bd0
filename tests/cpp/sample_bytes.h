#pragma once
// Byte builders for the reader tests: samples in any type and byte order, zlib and gzip
// streams, and little helpers to poke binary header fields.
#include <gtest/gtest.h>
#include <sinew/error.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <string>

namespace sinew::test {

// Sample values offset, offset+1, ... encoded as type T in the given byte order.
template <typename T>
std::string encode(std::size_t n, double offset, bool big) {
  std::string out(n * sizeof(T), '\0');
  for (std::size_t i = 0; i < n; ++i) {
    T v = static_cast<T>(offset + double(i));
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (big) std::reverse(b, b + sizeof(T));
    std::memcpy(&out[i * sizeof(T)], b, sizeof(T));
  }
  return out;
}

// A deflate stream with a zlib (gzip = false) or gzip header.
inline std::string deflate_bytes(const std::string& data, bool gzip) {
  z_stream zs{};
  deflateInit2(&zs, 6, Z_DEFLATED, 15 + (gzip ? 16 : 0), 8, Z_DEFAULT_STRATEGY);
  std::string out(deflateBound(&zs, data.size()) + 32, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = static_cast<uInt>(data.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

// Writes v at byte `offset` of `bytes` in the given byte order.
template <typename T>
void poke(std::string& bytes, std::size_t offset, T v, bool big) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  std::memcpy(&bytes[offset], b, sizeof(T));
}

// Runs the reader on `path` and checks it throws a FileError naming `blamed` (the path itself
// unless given) and containing `words`.
template <typename Reader>
void expect_file_error(Reader read, const std::string& path, const std::string& words,
                       const std::string& blamed = "") {
  try {
    read(path);
    ADD_FAILURE() << path << " was accepted";
  } catch (const FileError& e) {
    const std::string& named = blamed.empty() ? path : blamed;
    EXPECT_NE(std::string(e.what()).find(named), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << "wanted '" << words << "' in: " << e.what();
  }
}

}  // namespace sinew::test
