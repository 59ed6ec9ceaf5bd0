#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>

#include <cmath>
#include <limits>

namespace sinew {

Volume read_raw(const std::string& path, const RawLayout& layout) {
  return detail::guard_reader(path, [&] {
    Volume vol;
    vol.dims = layout.dims;
    check_dims(path, vol.dims);
    const std::size_t count = vol.voxel_count();
    const std::int64_t bytes =
        detail::checked_mul(path, static_cast<std::int64_t>(count),
                            static_cast<std::int64_t>(value_type_size(layout.type)), "the data size");
    const std::int64_t size = detail::file_size(path);
    if (layout.header_bytes < 0) throw FileError(path, "header bytes must not be negative");
    if (layout.header_bytes > size || size - layout.header_bytes != bytes)
      throw FileError(path, "file length disagrees with the layout: " + std::to_string(vol.dims[0]) + "x" +
                                std::to_string(vol.dims[1]) + "x" + std::to_string(vol.dims[2]) + " " +
                                value_type_name(layout.type) + " after " +
                                std::to_string(layout.header_bytes) + " header bytes needs " +
                                (bytes > std::numeric_limits<std::int64_t>::max() - layout.header_bytes
                                     ? std::string("more than 2^63")
                                     : std::to_string(bytes + layout.header_bytes)) +
                                " bytes, the file has " + std::to_string(size));
    for (int a = 0; a < 3; ++a) {
      if (!(layout.spacing[a] > 0) || !std::isfinite(layout.spacing[a]))
        throw FileError(path, "spacing must be positive and finite");
      if (!std::isfinite(layout.origin[a])) throw FileError(path, "origin must be finite");
    }
    detail::check_volume_memory(path, vol.dims, bytes);
    const std::string raw = detail::read_file(path, layout.header_bytes, bytes);
    vol.values.resize(count);
    detail::decode_samples(raw.data(), count, layout.type, layout.big_endian, vol.values.data());
    vol.index_to_world.setIdentity();
    for (int a = 0; a < 3; ++a) {
      vol.index_to_world(a, a) = layout.spacing[a];
      vol.index_to_world(a, 3) = layout.origin[a];
    }
    vol.original_type = layout.type;
    vol.source = path;
    return vol;
  });
}

}  // namespace sinew
