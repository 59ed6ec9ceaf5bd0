// Headerless samples: the first 8 input bytes choose the layout (what a user types into the
// import dialog or a session's `raw` block), the rest is the file.
//   byte 0: sample type (low 4 bits, mod 10), big endian (bit 7)
//   bytes 1-3: each dimension: bits 0-5 the size 0..63; bit 6 makes it huge (2^(31+size%32)),
//              bit 7 negative
//   byte 4: header bytes 0..127; bit 7 makes it negative
//   bytes 5-7: spacing per axis: 0 zero, 255 NaN, 254 +inf, 253 -1, else byte/16
#include "fuzz_common.h"

#include <cmath>
#include <limits>

namespace {

std::int64_t dim(std::uint8_t b) {
  std::int64_t d = b & 0x3f;
  if (b & 0x40) d = std::int64_t(1) << (31 + d % 32);
  return (b & 0x80) ? -d : d;
}

double spacing(std::uint8_t b) {
  switch (b) {
    case 0: return 0.0;
    case 255: return std::numeric_limits<double>::quiet_NaN();
    case 254: return std::numeric_limits<double>::infinity();
    case 253: return -1.0;
    default: return b / 16.0;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 8) return 0;
  sinew::RawLayout layout;
  layout.type = static_cast<sinew::ValueType>((data[0] & 0x0f) % 10);
  layout.big_endian = data[0] & 0x80;
  for (int a = 0; a < 3; ++a) layout.dims[a] = dim(data[1 + a]);
  layout.header_bytes = (data[4] & 0x80) ? -std::int64_t(data[4] & 0x7f) - 1 : data[4];
  for (int a = 0; a < 3; ++a) layout.spacing[a] = spacing(data[5 + a]);
  sinew_fuzz::Files files;
  const std::string path = files.put("x.raw", {reinterpret_cast<const char*>(data) + 8, size - 8});
  sinew_fuzz::read_guarded([&] { return sinew::read_raw(path, layout); });
  return 0;
}
