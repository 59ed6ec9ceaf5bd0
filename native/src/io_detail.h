#pragma once
// Helpers shared by the volume readers and writers; not part of the public API.
#include <sinew/error.h>
#include <sinew/volume.h>

#include <array>
#include <cstdint>
#include <functional>
#include <new>
#include <stdexcept>
#include <streambuf>
#include <string>
#include <vector>

namespace sinew::detail {

std::int64_t file_size(const std::string& path);  // throws FileError when missing
// Reads `length` bytes (all from `offset` when -1) after checking the file holds them and the
// memory limit allows them.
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

// Writes to a temp file beside `path` ("<path>.tmp<pid>") through `writer`, flushes it to disk
// (fsync) and renames it into place. When the writer throws, or the data cannot be flushed, the
// temp file is removed and the old file at `path` stays as it was: a partial file never
// replaces a good one.
void write_atomically(const std::string& path, const std::function<void(const std::string&)>& writer);
// fsync()s a written file (opened anew); throws FileError naming `blame` on failure.
void sync_file(const std::string& file, const std::string& blame);

// A seekable output file that notices every failed write (disk full, quota, I/O error): a
// streambuf over a POSIX descriptor. The first failure is kept and the stream goes bad;
// close() flushes, fsyncs and closes, and throws FileError naming `blame` with the reason.
class CheckedFileBuf : public std::streambuf {
 public:
  CheckedFileBuf(const std::string& file, const std::string& blame);  // creates or truncates
  ~CheckedFileBuf() override;
  CheckedFileBuf(const CheckedFileBuf&) = delete;
  CheckedFileBuf& operator=(const CheckedFileBuf&) = delete;
  void close();                         // throws FileError on any write, flush, sync or close failure
  int error() const { return error_; }  // errno of the first failure, 0 if none

 protected:
  int_type overflow(int_type c) override;
  std::streamsize xsputn(const char* s, std::streamsize n) override;
  int sync() override;
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override;
  pos_type seekpos(pos_type pos, std::ios_base::openmode which) override;

 private:
  bool flush_buffer();
  bool write_all(const char* p, std::size_t n);
  int fd_ = -1;
  int error_ = 0;
  std::string blame_;
  std::vector<char> buffer_;
};

// Runs a reader: sinew's errors pass; running out of memory, and any other exception (the
// libraries' own, GDCM's bare strings), become a FileError naming `path`, so that Python gets
// a clear message instead of MemoryError, a RuntimeError or an abort. `failure` says what
// failed ("not a readable VDB file").
template <class Read>
auto guard_reader(const std::string& path, Read&& read, const std::string& failure = "cannot read the file")
    -> decltype(read()) {
  try {
    return read();
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw FileError(path, "not enough memory to read the file");
  } catch (const std::length_error&) {
    throw FileError(path, "not enough memory to read the file (a size in it is too large)");
  } catch (const std::exception& e) {
    throw FileError(path, failure + ": " + e.what());
  } catch (...) {
    throw FileError(path, failure + " (corrupt file)");
  }
}

// --- Header numbers: every parse goes through these, so each message names its field. ---

// Whitespace-separated numbers of a header field; throws FileError naming the field.
std::vector<double> parse_numbers(const std::string& path, const std::string& field,
                                  const std::string& text);
// The same, each finite ("space directions: nan is not a finite number").
std::vector<double> parse_finite(const std::string& path, const std::string& field, const std::string& text);
// One whole number in [lo, hi] written as an integer ("line skip: 'two' is not a whole number").
std::int64_t parse_integer(const std::string& path, const std::string& field, const std::string& text,
                           std::int64_t lo, std::int64_t hi);
// A parsed number that must be whole and in [lo, hi] before it becomes an integer;
// `unit` names what it counts ("sizes: inf is not a whole number of voxels").
std::int64_t whole_number(const std::string& path, const std::string& field, double value, std::int64_t lo,
                          std::int64_t hi, const std::string& unit = "");
// One dimension (a count of voxels) from a parsed number: whole, at least 1, at most kMaxVoxels
// ("sizes: inf is not a whole number of voxels", "DimSize: dimensions must be positive, got 0").
std::int64_t whole_dimension(const std::string& path, const std::string& field, double value);
// A number as a message shows it ("inf", "nan", "1e+300", "512").
std::string show_number(double v);
// At most `max` characters of file text, for quoting in a message.
std::string excerpt(const std::string& text, std::size_t max = 80);

// a * b and a + b for non-negative sizes; throws FileError(path, "<what> overflows") instead of
// wrapping round.
std::int64_t checked_mul(const std::string& path, std::int64_t a, std::int64_t b, const char* what);
std::int64_t checked_add(const std::string& path, std::int64_t a, std::int64_t b, const char* what);

// Checks that a volume of `dims` decoded from `decode_bytes` of samples (0 if it needs no
// separate buffer) fits the memory limit; throws FileError naming `path`.
void check_volume_memory(const std::string& path, const std::array<std::int64_t, 3>& dims,
                         std::int64_t decode_bytes);

std::string lower(std::string s);
std::string trim(const std::string& s);
bool ends_with(const std::string& s, const std::string& suffix);
std::string dirname(const std::string& path);
std::string join_path(const std::string& dir, const std::string& name);

}  // namespace sinew::detail
