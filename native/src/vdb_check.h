#pragma once
// A structural check of VDB files before OpenVDB reads them; not public API.
//
// OpenVDB trusts every count and length in a file: a crafted 2 KB file can make it allocate
// gigabytes (a string length, a Blosc or zip chunk size, a root node with 2^32 children) and
// read past the end without noticing. The checks here walk the same bytes in the same order as
// OpenVDB 10's io::File (format versions 222 to 224), bounding every length by the bytes left,
// so that only a file whose structure holds together reaches OpenVDB.
#include <cstdint>
#include <string>
#include <vector>

namespace sinew::detail {

struct VdbGridEntry {
  std::string unique_name;  // as stored ("name" or "name\x1eN" for a repeated name)
  std::string grid_name;    // without the suffix
  std::string type;         // grid type without "_HalfFloat"
  bool half = false;        // values stored as 16-bit floats
  std::string parent;       // instance parent's unique name, empty if none
  std::int64_t grid_pos = 0, block_pos = 0, end_pos = 0;
};

struct VdbFileEntries {
  std::uint32_t version = 0;
  std::vector<VdbGridEntry> grids;  // in file order
};

// Checks the header, the file metadata and every grid descriptor of `path`; throws FileError.
VdbFileEntries check_vdb_file(const std::string& path);

// The grid OpenVDB's File::readGrid(name) reads (its findDescriptor rules); nullptr if none.
const VdbGridEntry* find_vdb_grid(const VdbFileEntries& file, const std::string& name);

// Checks the data of one float or Int32 grid (compression, metadata, transform, topology,
// buffers) and of its instance parent; returns the bytes OpenVDB will allocate for the tree.
// Throws FileError.
std::uint64_t check_vdb_scalar_grid(const std::string& path, const VdbFileEntries& file,
                                   const VdbGridEntry& grid);

}  // namespace sinew::detail
