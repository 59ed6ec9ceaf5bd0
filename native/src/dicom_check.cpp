// The structure check of DICOM files (see dicom_check.h). It follows GDCM 3.0's readers
// (FileMetaInformation::Read, DataSet::Read, Explicit/ImplicitDataElement, Item,
// SequenceOfItems, SequenceOfFragments), refusing what they would assert on.
#include "dicom_check.h"

#include "io_detail.h"

#include <sinew/memory.h>

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <set>
#include <stdexcept>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace sinew::detail {

namespace {

constexpr std::uint32_t kUndefined = 0xffffffffu;
constexpr std::uint32_t kItem = 0xfffee000u, kItemEnd = 0xfffee00du, kSequenceEnd = 0xfffee0ddu;
constexpr std::uint32_t kPixelData = 0x7fe00010u;
constexpr int kMaxDepth = 32;  // sequences nested deeper are refused (GDCM recurses per level)

struct Corrupt : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string tag_name(std::uint32_t tag) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "(%04x,%04x)", tag >> 16, tag & 0xffff);
  return buf;
}

enum class Vr { None, Short, Long, SQ, UN, OB_OW, UL };

// GDCM's VRs (PS3.5 table 6.2-1); Long: a 4-byte length after 2 reserved bytes.
Vr vr_kind(char a, char b) {
  static const char* const kShort[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS",
                                       "LO", "LT", "PN", "SH", "SL", "SS", "ST", "TM", "UI", "US"};
  static const char* const kLong[] = {"OD", "OF", "OL", "OV", "SV", "UC", "UR", "UT", "UV"};
  if (a == 'U' && b == 'L') return Vr::UL;
  if (a == 'S' && b == 'Q') return Vr::SQ;
  if (a == 'U' && b == 'N') return Vr::UN;
  if (a == 'O' && (b == 'B' || b == 'W')) return Vr::OB_OW;
  for (const char* v : kShort)
    if (v[0] == a && v[1] == b) return Vr::Short;
  for (const char* v : kLong)
    if (v[0] == a && v[1] == b) return Vr::Long;
  return Vr::None;
}

// Bytes of the file (read as needed) or of an inflated data set.
class Source {
 public:
  Source(const std::string& file) : fd_(::open(file.c_str(), O_RDONLY | O_CLOEXEC)) {
    if (fd_ < 0) throw Corrupt("cannot open the file");
    struct stat st {};
    if (::fstat(fd_, &st) != 0) throw Corrupt("cannot read the file size");
    size_ = static_cast<std::uint64_t>(st.st_size);
  }
  explicit Source(const std::string* bytes) : mem_(bytes), size_(bytes->size()) {}
  ~Source() {
    if (fd_ >= 0) ::close(fd_);
  }
  Source(const Source&) = delete;
  Source& operator=(const Source&) = delete;
  std::uint64_t size() const { return size_; }
  void read(std::uint64_t at, void* out, std::size_t n) const {
    if (at > size_ || n > size_ - at) throw Corrupt("file is truncated");
    if (mem_) {
      std::memcpy(out, mem_->data() + at, n);
      return;
    }
    // Element headers are a few bytes each: read through a window of the file, not a
    // system call per field.
    auto* p = static_cast<char*>(out);
    while (n > 0) {
      if (at < window_at_ || at >= window_at_ + window_.size()) load_window(at);
      const std::size_t k = std::min<std::size_t>(n, window_at_ + window_.size() - at);
      std::memcpy(p, window_.data() + (at - window_at_), k);
      p += k;
      at += k;
      n -= k;
    }
  }
  std::string bytes(std::uint64_t at, std::size_t n) const {
    std::string s(n, '\0');
    read(at, s.data(), n);
    return s;
  }

 private:
  void load_window(std::uint64_t at) const {
    constexpr std::uint64_t kWindow = 1 << 16;
    window_at_ = at;
    window_.resize(static_cast<std::size_t>(std::min(kWindow, size_ - at)));
    std::size_t done = 0;
    while (done < window_.size()) {
      const ssize_t r =
          ::pread(fd_, window_.data() + done, window_.size() - done, static_cast<off_t>(at + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) throw Corrupt("read failed");
      done += static_cast<std::size_t>(r);
    }
  }

  int fd_ = -1;
  const std::string* mem_ = nullptr;
  std::uint64_t size_ = 0;
  mutable std::vector<char> window_;
  mutable std::uint64_t window_at_ = 0;
};

class Walker {
 public:
  Walker(const Source& src, bool explicit_vr, bool big_endian)
      : src_(src), explicit_(explicit_vr), big_(big_endian) {}

  // The data elements in [pos, end) of one data set; with `until_delimiter` it ends at an item
  // end marker instead. Returns the position after it. `strict`: hold the data set to the rules
  // of an item's (GDCM recounts its length from its elements).
  std::uint64_t dataset(std::uint64_t pos, std::uint64_t end, bool until_delimiter, int depth,
                        bool strict = false) {
    std::set<std::uint32_t> seen;  // inside items GDCM recounts lengths from unique elements
    const bool nested = depth > 0 || strict;
    strict_ = strict;
    while (true) {
      if (pos == end) {
        if (until_delimiter) throw Corrupt("an item of undefined length has no end marker");
        return pos;
      }
      const std::uint32_t tag = tag_at(pos, end);
      if (tag == kItemEnd) {
        need(pos, 8, end, tag);
        if (!until_delimiter) throw Corrupt("an item end marker lies outside an item");
        return pos + 8;
      }
      if (tag == kItem || tag == kSequenceEnd)
        throw Corrupt("a sequence marker " + tag_name(tag) + " lies outside a sequence");
      if (tag == 0x00ff4aa5u) throw Corrupt("element " + tag_name(tag) + " is not supported");
      if (nested) {
        const std::uint16_t group = static_cast<std::uint16_t>(tag >> 16);
        if (group < 0x0008 && group != 0x0004)
          throw Corrupt("element " + tag_name(tag) + " is not allowed inside an item");
        if (!seen.insert(tag).second)
          throw Corrupt("element " + tag_name(tag) + " appears twice in one item");
      }
      pos = element(pos, end, tag, depth);
    }
  }

  // One data element at `pos` (its tag already read); returns the position after it.
  std::uint64_t element(std::uint64_t pos, std::uint64_t end, std::uint32_t tag, int depth);
  std::uint32_t tag_at(std::uint64_t pos, std::uint64_t end) const {
    if (end - pos < 4)
      throw Corrupt(end == src_.size() ? "file is truncated (a partial data element at its end)"
                                       : "a partial data element at the end of an item or sequence");
    unsigned char b[4];
    src_.read(pos, b, 4);
    return std::uint32_t(u16(b)) << 16 | u16(b + 2);
  }

 private:
  std::uint16_t u16(const unsigned char* b) const {
    return big_ ? std::uint16_t(b[0] << 8 | b[1]) : std::uint16_t(b[1] << 8 | b[0]);
  }
  std::uint32_t u32(const unsigned char* b) const {
    return big_ ? std::uint32_t(b[0]) << 24 | std::uint32_t(b[1]) << 16 | std::uint32_t(b[2]) << 8 | b[3]
                : std::uint32_t(b[3]) << 24 | std::uint32_t(b[2]) << 16 | std::uint32_t(b[1]) << 8 | b[0];
  }
  void need(std::uint64_t pos, std::uint64_t n, std::uint64_t end, std::uint32_t tag) const {
    if (n > end - pos)
      throw Corrupt(end == src_.size()
                        ? "file is truncated inside element " + tag_name(tag)
                        : "element " + tag_name(tag) + " runs past the end of its item or sequence");
  }
  std::uint32_t u32_at(std::uint64_t pos) const {
    unsigned char b[4];
    src_.read(pos, b, 4);
    return u32(b);
  }

  // Items of a sequence at `pos`: of `length` bytes, or up to its end marker when undefined.
  std::uint64_t sequence(std::uint64_t pos, std::uint64_t end, std::uint32_t length, bool explicit_vr,
                         int depth) {
    if (depth + 1 > kMaxDepth)
      throw Corrupt("sequences are nested more than " + std::to_string(kMaxDepth) + " deep");
    const bool saved = explicit_;
    explicit_ = explicit_vr;
    const std::uint64_t stop = length == kUndefined ? end : pos + length;
    while (true) {
      if (length != kUndefined && pos == stop) break;
      if (stop - pos < 8)
        throw Corrupt(length == kUndefined ? "a sequence of undefined length has no end marker"
                                           : "a partial item at the end of a sequence");
      const std::uint32_t tag = tag_at(pos, stop);
      const std::uint32_t item_length = u32_at(pos + 4);
      pos += 8;
      if (tag == kSequenceEnd) {
        if (length != kUndefined) throw Corrupt("a sequence end marker lies in a sequence of defined length");
        break;
      }
      if (tag != kItem) throw Corrupt("a sequence holds " + tag_name(tag) + " where an item should start");
      if (item_length == kUndefined) {
        pos = dataset(pos, stop, true, depth + 1);
      } else {
        if (item_length > stop - pos)
          throw Corrupt("an item claims " + std::to_string(item_length) + " bytes, " +
                        std::to_string(stop - pos) + " are left");
        if (item_length % 2 != 0) throw Corrupt("an item has an odd length");
        pos = dataset(pos, pos + item_length, false, depth + 1);
      }
    }
    explicit_ = saved;
    return pos;
  }

  // Encapsulated pixel data: items of defined length (the offset table, then fragments) up to
  // the sequence end marker.
  std::uint64_t fragments(std::uint64_t pos, std::uint64_t end) {
    while (true) {
      if (end - pos < 8) throw Corrupt("file is truncated inside the encapsulated pixel data");
      const std::uint32_t tag = tag_at(pos, end);
      const std::uint32_t length = u32_at(pos + 4);
      pos += 8;
      if (tag == kSequenceEnd) return pos;
      if (tag != kItem)
        throw Corrupt("the encapsulated pixel data holds " + tag_name(tag) +
                      " where a fragment should start");
      if (length == kUndefined || length > end - pos)
        throw Corrupt(
            "file is truncated: a pixel data fragment claims " +
            (length == kUndefined ? std::string("an undefined length") : std::to_string(length) + " bytes") +
            ", " + std::to_string(end - pos) + " are left");
      pos += length;
    }
  }

  const Source& src_;
  bool explicit_;
  bool big_;
  bool strict_ = false;
};

std::uint64_t Walker::element(std::uint64_t pos, std::uint64_t end, std::uint32_t tag, int depth) {
  const std::uint16_t group = static_cast<std::uint16_t>(tag >> 16);
  Vr vr = Vr::None;
  std::uint32_t length = 0;
  if (explicit_) {
    need(pos, 8, end, tag);
    unsigned char b[8];
    src_.read(pos, b, 8);
    vr = vr_kind(static_cast<char>(b[4]), static_cast<char>(b[5]));
    if (vr == Vr::None) throw Corrupt("element " + tag_name(tag) + " has an unknown VR");
    if (vr == Vr::Long || vr == Vr::SQ || vr == Vr::UN || vr == Vr::OB_OW) {
      need(pos, 12, end, tag);
      length = u32_at(pos + 8);
      pos += 12;
    } else {
      length = u16(b + 6);
      pos += 8;
      if (vr == Vr::UL && length == 6 && group == 0x0009) length = 4;  // GDCM's SIEMENS Leonardo fix-up
    }
  } else {
    need(pos, 8, end, tag);
    length = u32_at(pos + 4);
    pos += 8;
    // GDCM's fix-ups of two known broken writers, mirrored so that the walk stays in step.
    if (length == 13 && tag != 0x00080070u && tag != 0x00080080u) length = 10;
    if (length == 0x31f031cu && tag == 0x031e0324u) length = 202;
  }
  if (length == kUndefined) {
    if (explicit_) {
      if (vr == Vr::SQ) {
        if (tag == kPixelData) throw Corrupt("the pixel data is a sequence");
        return sequence(pos, end, kUndefined, explicit_, depth);
      }
      if (tag == kPixelData && (vr == Vr::OB_OW || vr == Vr::UN)) return fragments(pos, end);
      if (vr == Vr::UN) return sequence(pos, end, kUndefined, false, depth);  // CP 246: implicit inside
      throw Corrupt("element " + tag_name(tag) + " has an undefined length its VR does not allow");
    }
    if (tag == kPixelData) return fragments(pos, end);
    return sequence(pos, end, kUndefined, false, depth);
  }
  if ((depth > 0 || strict_) && length % 2 != 0)
    throw Corrupt("element " + tag_name(tag) + " inside an item has an odd length");
  if (length > end - pos)
    throw Corrupt(tag == kPixelData && end == src_.size()
                      ? "file is truncated: the pixel data needs " + std::to_string(length) + " bytes, " +
                            std::to_string(end - pos) + " are left"
                      : "element " + tag_name(tag) + " claims " + std::to_string(length) + " bytes, " +
                            std::to_string(end - pos) + " are left");
  if (explicit_ && vr == Vr::SQ) {
    if (tag == kPixelData) throw Corrupt("the pixel data is a sequence");
    if (length > 0) sequence(pos, pos + length, length, true, depth);
  } else if (!explicit_ && length >= 8 && tag_at(pos, pos + length) == kItem) {
    sequence(pos, pos + length, length, false, depth);  // a sequence GDCM may parse later
  }
  return pos + length;
}

// Inflates the deflated data set of a Deflated Explicit VR file (raw deflate, as DICOM writes
// it, or gzip), within the memory limit.
std::string inflate_dataset(const Source& src, std::uint64_t start, const std::string& file) {
  const std::string z = src.bytes(start, static_cast<std::size_t>(src.size() - start));
  const bool gz =
      z.size() >= 2 && static_cast<unsigned char>(z[0]) == 0x1f && static_cast<unsigned char>(z[1]) == 0x8b;
  z_stream zs{};
  if (inflateInit2(&zs, gz ? 15 + 16 : -15) != Z_OK) throw Corrupt("zlib initialisation failed");
  std::string out;
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(z.data()));
  zs.avail_in = static_cast<uInt>(std::min<std::size_t>(z.size(), 1u << 30));
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    const std::size_t grow = std::max<std::size_t>(out.size(), 1 << 16);
    check_allocation(out.size() + grow, "the inflated DICOM data set", file);
    const std::size_t have = out.size();
    out.resize(have + grow);
    zs.next_out = reinterpret_cast<Bytef*>(out.data() + have);
    zs.avail_out = static_cast<uInt>(grow);
    rc = ::inflate(&zs, Z_NO_FLUSH);
    out.resize(have + grow - zs.avail_out);
    if (rc != Z_OK && rc != Z_STREAM_END) {
      inflateEnd(&zs);
      throw Corrupt("the deflated data set is corrupt");
    }
    if (rc == Z_OK && zs.avail_in == 0 && zs.avail_out != 0) {
      inflateEnd(&zs);
      throw Corrupt("the deflated data set is truncated");
    }
  }
  inflateEnd(&zs);
  return out;
}

std::string trim_value(std::string s) {
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}

}  // namespace

// Walks `file` as GDCM will read it. A file without the "DICM" preamble counts as DICOM only
// when it starts like one in the way GDCM guesses (group 0002, or group 0008 in either VR form).
DicomCheck check_dicom_structure(const std::string& file) {
  DicomCheck result;
  try {
    const Source src(file);
    const std::uint64_t size = src.size();
    const bool preamble = size >= 132 && src.bytes(128, 4) == "DICM";
    std::uint64_t pos = preamble ? 132 : 0;
    auto group_at = [&](std::uint64_t at) -> int {
      if (size - at < 4) return -1;
      unsigned char b[2];
      src.read(at, b, 2);
      return b[1] << 8 | b[0];
    };
    bool has_meta = false;
    std::string syntax;
    Walker meta(src, true, false);  // the file meta group is explicit VR little endian
    while (group_at(pos) == 0x0002) {
      has_meta = true;
      result.dicom = true;
      const std::uint32_t tag = meta.tag_at(pos, size);
      if (tag == 0x00020010u && size - pos >= 8) {
        unsigned char b[8];
        src.read(pos, b, 8);
        const std::size_t n = std::size_t(b[7]) << 8 | b[6];
        if (b[4] == 'U' && b[5] == 'I' && n <= size - pos - 8 && n <= 64)
          syntax = trim_value(src.bytes(pos + 8, n));
      }
      if (size - pos >= 8 && tag != 0x00020010u) {
        unsigned char b[8];
        src.read(pos, b, 8);
        const Vr vr = vr_kind(static_cast<char>(b[4]), static_cast<char>(b[5]));
        // GDCM's meta reader asserts on these.
        if (vr == Vr::SQ) throw Corrupt("the file meta group holds a sequence");
        if ((vr == Vr::Long || vr == Vr::UN || vr == Vr::OB_OW) && size - pos >= 12) {
          unsigned char l[4];
          src.read(pos + 8, l, 4);
          if (l[0] == 0xff && l[1] == 0xff && l[2] == 0xff && l[3] == 0xff)
            throw Corrupt("the file meta group holds an element of undefined length");
        }
      }
      pos = meta.element(pos, size, tag, 0);
      // GDCM reads the tag after each meta element: the file must go on.
      if (size - pos < 4) throw Corrupt("file is truncated after the file meta group");
    }
    bool explicit_vr = true, big = false, deflated = false;
    if (has_meta) {
      if (syntax.empty()) throw Corrupt("the file meta group has no TransferSyntaxUID");
      if (syntax == "1.2.840.10008.1.2")
        explicit_vr = false;
      else if (syntax == "1.2.840.10008.1.2.2")
        big = true;
      else if (syntax == "1.2.840.10008.1.2.1.99")
        deflated = true;
    } else {
      // GDCM's guess for a data set without a meta group (FileMetaInformation::ReadCompat).
      if (size - pos < 8) {
        if (preamble) throw Corrupt("file is truncated after the DICM preamble");
        return result;  // too short to be DICOM
      }
      unsigned char b[8];
      src.read(pos, b, 8);
      const int group = b[1] << 8 | b[0];
      const bool vr = vr_kind(static_cast<char>(b[4]), static_cast<char>(b[5])) != Vr::None;
      if (group == 0x0008) {
        explicit_vr = vr;
      } else if (group == 0x0800 && vr) {
        big = true;
      } else {
        if (!preamble) return result;  // not DICOM (GDCM's other guesses are left alone)
        throw Corrupt("the data set starts with neither a file meta group nor group 0008");
      }
      result.dicom = true;
    }
    result.dicom = true;
    // Without the preamble GDCM reads an implicit data set by its total length (lengths
    // recounted from the elements, as in an item).
    const bool strict = !preamble && !explicit_vr;
    if (deflated) {
      const std::string data = inflate_dataset(src, pos, file);
      const Source inflated(&data);
      Walker(inflated, true, false).dataset(0, data.size(), false, 0);
    } else {
      Walker(src, explicit_vr, big).dataset(pos, size, false, 0, strict);
    }
  } catch (const Corrupt& e) {
    result.problem = e.what();
  }
  return result;
}

}  // namespace sinew::detail
