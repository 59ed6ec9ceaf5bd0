// The structural check of VDB files (see vdb_check.h). It mirrors, read for read, what
// OpenVDB 10 does in io::File::open, File::readGrid, MetaMap::readMeta, Transform::read,
// DelayedLoadMetadata::readValue and the topology and buffer reads of Tree_float_5_4_3 (and of
// Tree_int32_5_4_3, whose 4-byte values are laid out the same), and
// refuses anything whose lengths do not fit the bytes that follow.
#include "vdb_check.h"

#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/memory.h>

#include <openvdb/Metadata.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <tuple>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace sinew::detail {

namespace {

constexpr std::uint32_t kFirstVersion = 222;  // OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION
constexpr std::uint32_t kLastVersion = 224;   // OPENVDB_FILE_VERSION of OpenVDB 10
constexpr std::uint32_t kZip = 0x1, kActiveMask = 0x2, kBlosc = 0x4;
// Root keys within +-2^29: the widest bounding box (2^30 + 4096 voxels) still fits the int32
// maths of OpenVDB's CoordBBox.
constexpr std::int32_t kMaxCoord = 1 << 29;
constexpr std::size_t kMaxNameBytes = 1 << 16;
const char* const kFloatTree = "Tree_float_5_4_3";
const char* const kInt32Tree = "Tree_int32_5_4_3";

// Sequential reads of a file with every length checked against its size.
class Bytes {
 public:
  explicit Bytes(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw FileError(path, std::string("cannot open for reading: ") + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd_, &st) != 0) throw FileError(path, "cannot read the file size");
    size_ = static_cast<std::uint64_t>(st.st_size);
  }
  ~Bytes() { ::close(fd_); }
  Bytes(const Bytes&) = delete;
  Bytes& operator=(const Bytes&) = delete;

  [[noreturn]] void corrupt(const std::string& why) const {
    throw FileError(path_, "not a readable VDB file: " + why);
  }
  std::uint64_t size() const { return size_; }
  std::uint64_t pos() const { return pos_; }
  std::uint64_t left() const { return size_ - pos_; }
  void seek(std::int64_t p, const char* what) {
    if (p < 0 || static_cast<std::uint64_t>(p) > size_)
      corrupt(std::string(what) + " (offset " + std::to_string(p) + ") lies outside the file's " +
              std::to_string(size_) + " bytes");
    pos_ = static_cast<std::uint64_t>(p);
  }
  void need(std::uint64_t n, const std::string& what) const {
    if (n > left())
      corrupt("the file is truncated or corrupt: " + what + " needs " + std::to_string(n) + " bytes, " +
              std::to_string(left()) + " are left");
  }
  void read(void* out, std::size_t n, const std::string& what) {
    need(n, what);
    auto* p = static_cast<char*>(out);
    std::size_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd_, p + done, n - done, static_cast<off_t>(pos_ + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) corrupt("read failed");
      done += static_cast<std::size_t>(r);
    }
    pos_ += n;
  }
  void skip(std::uint64_t n, const std::string& what) {
    need(n, what);
    pos_ += n;
  }
  template <typename T>
  T get(const std::string& what) {
    T v;
    read(&v, sizeof v, what);  // VDB files are little endian, as this machine
    return v;
  }
  std::string string(const std::string& what, std::size_t max) {
    const std::uint32_t n = get<std::uint32_t>(what + "'s length");
    if (n > max)
      corrupt(what + " claims " + std::to_string(n) + " bytes, more than the " + std::to_string(max) +
              " allowed");
    std::string s(n, '\0');
    read(s.data(), n, what);
    return s;
  }

 private:
  std::string path_;
  int fd_ = -1;
  std::uint64_t size_ = 0, pos_ = 0;
};

// Sizes of the fixed-size metadata types OpenVDB registers (TypedMetadata<T>::readValue reads
// sizeof(T), whatever the stored size says).
template <typename T>
void add_fixed(std::map<std::string, std::size_t>& t) {
  t[openvdb::TypedMetadata<T>::staticTypeName()] = sizeof(T);
}

const std::map<std::string, std::size_t>& fixed_metadata() {
  static const std::map<std::string, std::size_t> m = [] {
    namespace v = openvdb;
    std::map<std::string, std::size_t> t;
    add_fixed<bool>(t);
    add_fixed<double>(t);
    add_fixed<float>(t);
    add_fixed<std::int32_t>(t);
    add_fixed<std::int64_t>(t);
    add_fixed<v::Vec2i>(t);
    add_fixed<v::Vec2s>(t);
    add_fixed<v::Vec2d>(t);
    add_fixed<v::Vec3i>(t);
    add_fixed<v::Vec3s>(t);
    add_fixed<v::Vec3d>(t);
    add_fixed<v::Vec4i>(t);
    add_fixed<v::Vec4s>(t);
    add_fixed<v::Vec4d>(t);
    add_fixed<v::Mat4s>(t);
    add_fixed<v::Mat4d>(t);
    // Point index types are registered as Int32 / Int64 metadata.
    t[v::typeNameAsString<v::PointIndex32>()] = 4;
    t[v::typeNameAsString<v::PointIndex64>()] = 8;
    t[v::typeNameAsString<v::PointDataIndex32>()] = 4;
    t[v::typeNameAsString<v::PointDataIndex64>()] = 8;
    return t;
  }();
  return m;
}

// A Blosc chunk of `n` bytes that must decompress to `expected` bytes: its header has to agree,
// since blosc_decompress_ctx trusts the header's sizes (not the buffer OpenVDB allocated).
// `padded`: compression::bloscCompress (DelayedLoadMetadata's) pads inputs below 128 bytes
// to 128, and its bloscDecompress accepts that.
void blosc_chunk(Bytes& in, std::int64_t n, std::uint64_t expected, const std::string& what,
                 bool padded = false) {
  if (n < 16)
    in.corrupt(what + " is a Blosc chunk of " + std::to_string(n) + " bytes, shorter than its header");
  in.need(static_cast<std::uint64_t>(n), what);
  unsigned char h[16];
  in.read(h, 16, what);
  auto u32 = [&](int o) {
    return std::uint32_t(h[o]) | std::uint32_t(h[o + 1]) << 8 | std::uint32_t(h[o + 2]) << 16 |
           std::uint32_t(h[o + 3]) << 24;
  };
  const bool pad_ok = padded && expected <= 128 && u32(4) == 128;
  if (u32(12) != static_cast<std::uint64_t>(n) || (u32(4) != expected && !pad_ok))
    in.corrupt(what + ": its Blosc header (" + std::to_string(u32(4)) + " bytes from " +
               std::to_string(u32(12)) + ") disagrees with the " + std::to_string(expected) + " bytes from " +
               std::to_string(n) + " expected");
  in.skip(static_cast<std::uint64_t>(n) - 16, what);
}

// io::readData: `bytes` of values, Blosc, zip or plain.
void data(Bytes& in, std::uint32_t compression, std::uint64_t bytes, const std::string& what) {
  if (compression & (kBlosc | kZip)) {
    const auto n = in.get<std::int64_t>(what + "'s size");
    if (n <= 0) {  // stored uncompressed; OpenVDB reads -n bytes into a buffer of `bytes`
      if (n == std::numeric_limits<std::int64_t>::min() || static_cast<std::uint64_t>(-n) != bytes)
        in.corrupt(what + " claims " + std::to_string(n) + " uncompressed bytes where " +
                   std::to_string(bytes) + " belong");
      in.skip(bytes, what);
    } else if (compression & kBlosc) {
      blosc_chunk(in, n, bytes, what);
    } else {
      in.skip(static_cast<std::uint64_t>(n), what);  // zlib's uncompress stops at `bytes`
    }
  } else {
    in.skip(bytes, what);
  }
}

// io::readCompressedValues for a node of `count` values of which `active` are on.
void compressed_values(Bytes& in, std::uint32_t compression, bool half, std::uint32_t count,
                       std::uint32_t active, const char* what) {
  const auto meta = in.get<std::int8_t>(std::string(what) + " flags");
  if (meta == 2 || meta == 4 || meta == 5) in.skip(meta == 5 ? 8 : 4, std::string(what) + " inactive values");
  if (meta == 3 || meta == 4 || meta == 5) in.skip(count / 8, std::string(what) + " selection mask");
  const std::uint32_t n = (compression & kActiveMask) && meta != 6 ? active : count;
  if (half && n < 1) return;  // HalfReader reads nothing then
  data(in, compression, std::uint64_t(n) * (half ? 2 : 4), what);
}

std::uint32_t popcount(const unsigned char* mask, std::size_t bytes) {
  std::uint32_t n = 0;
  for (std::size_t i = 0; i < bytes; ++i) n += static_cast<std::uint32_t>(__builtin_popcount(mask[i]));
  return n;
}

// MetaMap::readMeta; `max_leaves` bounds DelayedLoadMetadata's per-leaf arrays.
void metadata(Bytes& in, const std::string& where, std::uint64_t max_leaves) {
  const auto count = in.get<std::uint32_t>(where + " count");
  if (count > in.left() / 12) in.corrupt(where + " claims " + std::to_string(count) + " entries");
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::string name = in.string(where + " name", std::min<std::uint64_t>(in.left(), kMaxNameBytes));
    const std::string type = in.string(where + " '" + excerpt(name, 40) + "' type", 256);
    const auto size = in.get<std::uint32_t>(where + " '" + excerpt(name, 40) + "' size");
    const std::string what = where + " '" + excerpt(name, 40) + "'";
    const auto& fixed = fixed_metadata();
    if (type == openvdb::StringMetadata::staticTypeName()) {
      in.skip(size, what);
    } else if (type == openvdb::io::DelayedLoadMetadata::staticTypeName()) {
      if (size == 0) continue;  // read as nothing
      const std::uint64_t start = in.pos();
      const auto leaves = in.get<std::uint32_t>(what);
      if (leaves > max_leaves) in.corrupt(what + " claims " + std::to_string(leaves) + " leaves");
      const auto mask_bytes = in.get<std::uint32_t>(what);
      if (mask_bytes > 0)
        blosc_chunk(in, mask_bytes, leaves, what, true);
      else
        in.skip(leaves, what);
      const auto size_bytes = in.get<std::uint32_t>(what);
      if (size_bytes != std::numeric_limits<std::uint32_t>::max()) {
        if (size_bytes > 0)
          blosc_chunk(in, size_bytes, std::uint64_t(leaves) * 8, what, true);
        else
          in.skip(std::uint64_t(leaves) * 8, what);
      }
      const std::uint64_t used = in.pos() - start;
      if (used < size) in.skip(size - used, what);  // forward-compatible padding it skips
    } else if (auto it = fixed.find(type); it != fixed.end()) {
      if (type == openvdb::BoolMetadata::staticTypeName()) {
        if (in.get<std::uint8_t>(what) > 1) in.corrupt(what + " is a bool that is neither 0 nor 1");
      } else {
        in.skip(it->second, what);
      }
    } else if (openvdb::Metadata::isRegisteredType(type)) {
      in.corrupt(what + " has the metadata type '" + excerpt(type, 40) +
                 "', which this reader does not check");
    } else {
      in.skip(size, what);  // UnknownMetadata keeps the raw bytes
    }
  }
}

// Transform::read for the linear maps (the frustum map is refused: read_vdb needs a linear one).
void transform(Bytes& in, const std::string& grid) {
  const std::string type = in.string("grid '" + grid + "' transform type", 256);
  static const std::map<std::string, std::uint64_t> sizes = {{"AffineMap", 128},
                                                             {"UnitaryMap", 128},
                                                             {"ScaleMap", 120},
                                                             {"UniformScaleMap", 120},
                                                             {"TranslationMap", 24},
                                                             {"ScaleTranslateMap", 144},
                                                             {"UniformScaleTranslateMap", 144}};
  auto it = sizes.find(type);
  if (type == "NonlinearFrustumMap") in.corrupt("grid '" + grid + "' has a non-linear (frustum) transform");
  if (it == sizes.end())
    in.corrupt("grid '" + grid + "' has the unknown transform type '" + excerpt(type, 40) + "'");
  in.skip(it->second, "grid '" + grid + "' transform");
}

struct Counts {
  std::uint64_t internal5 = 0, internal4 = 0, leaves = 0, tiles = 0;
};

// One root child: its key and the active-voxel count of each leaf, in the order OpenVDB
// reads their buffers.
struct RootChild {
  std::array<std::int32_t, 3> key{};
  std::vector<std::uint16_t> leaf_active;
};

void check_key(Bytes& in, const std::array<std::int32_t, 3>& k, const std::string& grid) {
  for (std::int32_t c : k)
    if (c < -kMaxCoord || c > kMaxCoord || (c & 4095) != 0)
      in.corrupt("grid '" + grid + "' has a root entry at (" + std::to_string(k[0]) + ", " +
                 std::to_string(k[1]) + ", " + std::to_string(k[2]) +
                 "), not a node origin within 2^29 voxels");
}

// Tree::readTopology then Tree::readBuffers of a Tree_float_5_4_3.
Counts tree(Bytes& in, const std::string& grid, std::uint32_t compression, bool half) {
  Counts c;
  in.skip(4, "grid '" + grid + "' buffer count");
  in.skip(4, "grid '" + grid + "' background");
  const auto tiles = in.get<std::uint32_t>("grid '" + grid + "' tile count");
  const auto children = in.get<std::uint32_t>("grid '" + grid + "' child count");
  if (tiles == 0 && children == 0) return c;
  in.need(std::uint64_t(tiles) * 17, "grid '" + grid + "' root tiles");
  std::set<std::array<std::int32_t, 3>> keys;
  for (std::uint32_t t = 0; t < tiles; ++t) {
    std::array<std::int32_t, 3> k{};
    in.read(k.data(), 12, "a root tile");
    in.skip(4, "a root tile");
    if (in.get<std::uint8_t>("a root tile") > 1)
      in.corrupt("grid '" + grid + "' has a root tile whose active flag is neither 0 nor 1");
    check_key(in, k, grid);
    if (!keys.insert(k).second) in.corrupt("grid '" + grid + "' has two root entries at one place");
  }
  c.tiles = tiles;
  // A child needs its origin and two 4096-byte masks at least.
  if (children > in.left() / (12 + 8192))
    in.corrupt("grid '" + grid + "' claims " + std::to_string(children) + " root children");
  std::vector<RootChild> roots(children);
  std::vector<unsigned char> child5(4096), value5(4096), child4(512), value4(512), leaf(64);
  for (auto& r : roots) {
    in.read(r.key.data(), 12, "a root child");
    check_key(in, r.key, grid);
    if (!keys.insert(r.key).second) in.corrupt("grid '" + grid + "' has two root entries at one place");
    in.read(child5.data(), 4096, "a node's child mask");
    in.read(value5.data(), 4096, "a node's value mask");
    compressed_values(in, compression, half, 32768, popcount(value5.data(), 4096), "a node's values");
    ++c.internal5;
    for (std::size_t i = 0; i < 32768; ++i) {
      if (!(child5[i >> 3] >> (i & 7) & 1)) continue;
      in.read(child4.data(), 512, "a node's child mask");
      in.read(value4.data(), 512, "a node's value mask");
      compressed_values(in, compression, half, 4096, popcount(value4.data(), 512), "a node's values");
      ++c.internal4;
      for (std::size_t j = 0; j < 4096; ++j) {
        if (!(child4[j >> 3] >> (j & 7) & 1)) continue;
        in.read(leaf.data(), 64, "a leaf's value mask");
        r.leaf_active.push_back(static_cast<std::uint16_t>(popcount(leaf.data(), 64)));
        ++c.leaves;
      }
    }
  }
  // Buffers: root children in key order (OpenVDB's std::map<Coord>), leaves depth first. The
  // mask stored again before each buffer is skipped (the stream is seekable); the topology's
  // mask says how many values follow.
  std::sort(roots.begin(), roots.end(), [](const RootChild& a, const RootChild& b) { return a.key < b.key; });
  for (const auto& r : roots)
    for (std::uint16_t active : r.leaf_active) {
      in.skip(64, "a leaf's value mask");
      compressed_values(in, compression, half, 512, active, "a leaf's values");
    }
  return c;
}

// The grid's data from its position: compression, metadata, transform, and (unless it is an
// instance) its tree; returns the counts of the tree's nodes.
Counts grid_data(Bytes& in, const VdbGridEntry& g) {
  const std::string name = openvdb::io::GridDescriptor::nameAsString(g.unique_name);
  in.seek(g.grid_pos, ("grid '" + name + "'").c_str());
  const auto compression = in.get<std::uint32_t>("grid '" + name + "' compression");
  metadata(in, "grid '" + name + "' metadata", in.size() / 64 + 1);
  transform(in, name);
  Counts c;
  if (g.parent.empty()) c = tree(in, name, compression, g.half);
  if (in.pos() > static_cast<std::uint64_t>(g.end_pos))
    in.corrupt("grid '" + name + "' runs past the end its descriptor gives");
  return c;
}

}  // namespace

VdbFileEntries check_vdb_file(const std::string& path) {
  Bytes in(path);
  VdbFileEntries f;
  if (in.size() < 8 || in.get<std::int64_t>("the magic number") != openvdb::OPENVDB_MAGIC)
    throw FileError(path, "not a VDB file");
  f.version = in.get<std::uint32_t>("the format version");
  if (f.version < kFirstVersion)
    in.corrupt("format version " + std::to_string(f.version) +
               " is older than this reader supports (222, OpenVDB 2)");
  if (f.version > kLastVersion)
    in.corrupt("format version " + std::to_string(f.version) + " is newer than this reader supports (224)");
  in.skip(8, "the library version");
  if (in.get<char>("the grid offset flag") == 0)
    in.corrupt("it was written as a stream, without grid offsets (write it with openvdb::io::File)");
  char uuid[36];
  in.read(uuid, 36, "the file's UUID");
  for (int i = 0; i < 36; ++i) {
    const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
    if (dash ? uuid[i] != '-' : !std::isxdigit(static_cast<unsigned char>(uuid[i])))
      in.corrupt("its UUID is malformed");
  }
  metadata(in, "file metadata", in.size() / 64 + 1);
  const auto count = in.get<std::int32_t>("the grid count");
  if (count < 0 || static_cast<std::uint64_t>(count) > in.left() / 36)
    in.corrupt("it claims " + std::to_string(count) + " grids");
  for (std::int32_t i = 0; i < count; ++i) {
    VdbGridEntry g;
    g.unique_name = in.string("a grid name", kMaxNameBytes);
    g.grid_name = openvdb::io::GridDescriptor::stripSuffix(g.unique_name);
    const std::string shown = openvdb::io::GridDescriptor::nameAsString(g.unique_name);
    g.type = in.string("grid '" + shown + "' type", 256);
    const std::string half = "_HalfFloat";
    if (g.type.size() >= half.size() && g.type.compare(g.type.size() - half.size(), half.size(), half) == 0) {
      g.half = true;
      g.type.erase(g.type.size() - half.size());
    }
    g.parent = in.string("grid '" + shown + "' instance parent", kMaxNameBytes);
    g.grid_pos = in.get<std::int64_t>("grid '" + shown + "' offsets");
    g.block_pos = in.get<std::int64_t>("grid '" + shown + "' offsets");
    g.end_pos = in.get<std::int64_t>("grid '" + shown + "' offsets");
    const auto here = static_cast<std::int64_t>(in.pos());
    // (The block offset is not read on this path, and an instance has none.)
    if (g.grid_pos < here || g.end_pos < g.grid_pos || static_cast<std::uint64_t>(g.end_pos) > in.size())
      in.corrupt("grid '" + shown + "' has offsets " + std::to_string(g.grid_pos) + ", " +
                 std::to_string(g.block_pos) + ", " + std::to_string(g.end_pos) +
                 " that do not fit the file's " + std::to_string(in.size()) + " bytes");
    in.seek(g.end_pos, "the next grid");
    f.grids.push_back(std::move(g));
  }
  return f;
}

const VdbGridEntry* find_vdb_grid(const VdbFileEntries& file, const std::string& name) {
  using openvdb::io::GridDescriptor;
  const std::string unique = GridDescriptor::stringAsUniqueName(name);
  std::vector<const VdbGridEntry*> range;
  for (const auto& g : file.grids)
    if (g.grid_name == name) range.push_back(&g);
  if (range.empty())
    for (const auto& g : file.grids)
      if (g.grid_name == GridDescriptor::stripSuffix(unique)) range.push_back(&g);
  if (range.empty()) return nullptr;
  if (name == unique) return range.front();
  for (const auto* g : range)
    if (g->unique_name == unique || g->unique_name == name) return g;
  return nullptr;
}

std::uint64_t check_vdb_scalar_grid(const std::string& path, const VdbFileEntries& file,
                                   const VdbGridEntry& grid) {
  Bytes in(path);
  Counts c = grid_data(in, grid);
  if (!grid.parent.empty()) {
    const VdbGridEntry* parent = find_vdb_grid(file, openvdb::io::GridDescriptor::nameAsString(grid.parent));
    if (!parent)
      in.corrupt("grid '" + openvdb::io::GridDescriptor::nameAsString(grid.unique_name) +
                 "' is an instance of a missing grid");
    if (parent->type != grid.type || (parent->type != kFloatTree && parent->type != kInt32Tree))
      in.corrupt("grid '" + openvdb::io::GridDescriptor::nameAsString(grid.unique_name) +
                 "' is an instance of a grid of another type");
    c = grid_data(in, *parent);
  }
  using Root = openvdb::FloatTree::RootNodeType;
  using Leaf = openvdb::FloatTree::LeafNodeType;
  using Node5 = Root::ChildNodeType;
  using Node4 = Node5::ChildNodeType;
  const std::uint64_t bytes = c.internal5 * sizeof(Node5) + c.internal4 * sizeof(Node4) +
                              c.leaves * (sizeof(Leaf) + Leaf::SIZE * sizeof(float)) +
                              (c.tiles + c.internal5) * 64;
  return bytes;
}

}  // namespace sinew::detail
