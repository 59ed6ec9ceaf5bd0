#pragma once
// Helpers shared by the volume readers and writers; not part of the public API.
#include <sinew/volume.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace sinew::detail {

std::int64_t file_size(const std::string& path);  // throws FileError when missing
std::string read_file(const std::string& path, std::int64_t offset = 0, std::int64_t length = -1);
// Inflates gzip/zlib data to exactly `expected` bytes; throws FileError naming `path` when the
// stream is corrupt or shorter. Never allocates more than `expected`.
std::string inflate(const std::string& compressed, std::size_t expected, const std::string& path);
// Throws when `compressed_size` bytes of deflate data cannot inflate to `expected` bytes
// (deflate gains at most about 1032:1): a corrupt header is refused before its buffer exists.
void check_inflatable(const std::string& path, std::int64_t compressed_size, std::int64_t expected);
// Converts `count` samples of `type` (with the given byte order) to float32.
void decode_samples(const char* bytes, std::size_t count, ValueType type, bool big_endian,
                    float* out);
// Writes to a temp file beside `path` through `writer`, then renames it into place.
void write_atomically(const std::string& path, const std::function<void(const std::string&)>& writer);

// Whitespace-separated numbers of a header field; throws FileError naming the field.
std::vector<double> parse_numbers(const std::string& path, const std::string& field,
                                  const std::string& text);

std::string lower(std::string s);
std::string trim(const std::string& s);
bool ends_with(const std::string& s, const std::string& suffix);
std::string dirname(const std::string& path);
std::string join_path(const std::string& dir, const std::string& name);

}  // namespace sinew::detail
