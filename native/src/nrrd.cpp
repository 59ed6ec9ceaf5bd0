// NRRD / NHDR reader and writer (http://teem.sourceforge.net/nrrd/format.html): attached or
// detached data (single file, printf-style file list, LIST), raw, gzip and ascii encodings,
// every scalar type, both byte orders, space directions / spacings and space origin.
#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <zlib.h>
#include <Eigen/LU>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

namespace sinew {

using namespace detail;

namespace {

std::optional<ValueType> nrrd_type(const std::string& name) {
  static const std::map<std::string, ValueType> types = {
      {"signed char", ValueType::Int8}, {"int8", ValueType::Int8}, {"int8_t", ValueType::Int8},
      {"uchar", ValueType::UInt8}, {"unsigned char", ValueType::UInt8},
      {"uint8", ValueType::UInt8}, {"uint8_t", ValueType::UInt8},
      {"short", ValueType::Int16}, {"short int", ValueType::Int16},
      {"signed short", ValueType::Int16}, {"signed short int", ValueType::Int16},
      {"int16", ValueType::Int16}, {"int16_t", ValueType::Int16},
      {"ushort", ValueType::UInt16}, {"unsigned short", ValueType::UInt16},
      {"unsigned short int", ValueType::UInt16}, {"uint16", ValueType::UInt16},
      {"uint16_t", ValueType::UInt16},
      {"int", ValueType::Int32}, {"signed int", ValueType::Int32},
      {"int32", ValueType::Int32}, {"int32_t", ValueType::Int32},
      {"uint", ValueType::UInt32}, {"unsigned int", ValueType::UInt32},
      {"uint32", ValueType::UInt32}, {"uint32_t", ValueType::UInt32},
      {"longlong", ValueType::Int64}, {"long long", ValueType::Int64},
      {"long long int", ValueType::Int64}, {"signed long long", ValueType::Int64},
      {"signed long long int", ValueType::Int64}, {"int64", ValueType::Int64},
      {"int64_t", ValueType::Int64},
      {"ulonglong", ValueType::UInt64}, {"unsigned long long", ValueType::UInt64},
      {"unsigned long long int", ValueType::UInt64}, {"uint64", ValueType::UInt64},
      {"uint64_t", ValueType::UInt64},
      {"float", ValueType::Float32}, {"double", ValueType::Float64}};
  auto it = types.find(name);
  if (it == types.end()) return std::nullopt;
  return it->second;
}

// "(1,0,0) (0,1,0) none" -> vectors (none -> empty).
std::vector<std::vector<double>> parse_vectors(const std::string& path, const std::string& field,
                                               const std::string& text) {
  std::vector<std::vector<double>> out;
  std::size_t i = 0;
  while (i < text.size()) {
    if (std::isspace(static_cast<unsigned char>(text[i]))) { ++i; continue; }
    if (text.compare(i, 4, "none") == 0) { out.emplace_back(); i += 4; continue; }
    if (text[i] != '(') throw FileError(path, field + ": malformed vector list '" + excerpt(text) + "'");
    const auto close = text.find(')', i);
    if (close == std::string::npos) throw FileError(path, "field '" + field + "' misses ')'");
    std::string inner = text.substr(i + 1, close - i - 1);
    for (char& c : inner) if (c == ',') c = ' ';
    out.push_back(parse_finite(path, field, inner));
    i = close + 1;
  }
  return out;
}

struct Header {
  std::map<std::string, std::string> fields;
  std::vector<std::string> comments;
  std::vector<std::string> list_files;  // after "data file: LIST"
  std::int64_t data_offset = -1;        // attached data start
};

Header parse_header(const std::string& path) {
  const std::int64_t size = file_size(path);
  // Headers are small; reading at most 1 MiB keeps a binary file from being slurped whole.
  const std::string head = read_file(path, 0, std::min<std::int64_t>(size, 1 << 20));
  if (head.rfind("NRRD000", 0) != 0) throw FileError(path, "not a NRRD file (no NRRD000x magic)");
  Header h;
  std::size_t pos = head.find('\n');
  if (pos == std::string::npos) throw FileError(path, "NRRD header is truncated");
  ++pos;
  bool in_list = false;
  while (true) {
    const std::size_t eol = head.find('\n', pos);
    if (eol == std::string::npos) {
      // Header without data (detached): may end at EOF without a blank line.
      if (pos < head.size()) {
        std::string line = trim(head.substr(pos));
        if (!line.empty() && in_list) h.list_files.push_back(line);
        else if (!line.empty() && line[0] != '#') {
          const auto c = line.find(": ");
          if (c != std::string::npos) h.fields[lower(trim(line.substr(0, c)))] = trim(line.substr(c + 2));
        }
      }
      break;
    }
    std::string line = head.substr(pos, eol - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = eol + 1;
    if (line.empty()) { h.data_offset = static_cast<std::int64_t>(pos); break; }
    if (in_list) { h.list_files.push_back(trim(line)); continue; }
    if (line[0] == '#') { h.comments.push_back(line); continue; }
    if (line.find(":=") != std::string::npos) continue;  // key/value pairs: not needed
    const auto c = line.find(": ");
    if (c == std::string::npos) throw FileError(path, "malformed NRRD header line: '" + excerpt(line) + "'");
    const std::string key = lower(trim(line.substr(0, c)));
    const std::string value = trim(line.substr(c + 2));
    h.fields[key] = value;
    if ((key == "data file" || key == "datafile") && (value == "LIST" || value.rfind("LIST ", 0) == 0))
      in_list = true;
  }
  return h;
}

const std::string& need(const Header& h, const std::string& path, const std::string& key) {
  auto it = h.fields.find(key);
  if (it == h.fields.end()) throw FileError(path, "NRRD header misses the required field '" + key + "'");
  return it->second;
}

std::string field(const Header& h, const std::string& key, const std::string& fallback = "") {
  auto it = h.fields.find(key);
  return it == h.fields.end() ? fallback : it->second;
}

// A "data file" pattern holding exactly one integer conversion (%d, %i, %u, with an optional 0
// flag and width, e.g. %03d); "%%" is a literal '%'. Formatted here, never by printf: the
// pattern comes from the file.
class SlicePattern {
 public:
  SlicePattern(const std::string& path, const std::string& spec, const std::string& fmt) {
    auto bad = [&](const std::string& why) {
      return FileError(path,
                       "data file: the pattern '" + excerpt(fmt) + "' in '" + excerpt(spec) + "' " + why +
                           " (one integer conversion is allowed: %d, %i, %u or %0Nd; %% for a literal %)");
    };
    bool found = false;
    for (std::size_t i = 0; i < fmt.size(); ++i) {
      if (fmt[i] != '%') {
        (found ? suffix_ : prefix_) += fmt[i];
        continue;
      }
      if (i + 1 < fmt.size() && fmt[i + 1] == '%') {
        (found ? suffix_ : prefix_) += '%';
        ++i;
        continue;
      }
      if (found) throw bad("has more than one conversion");
      std::size_t j = i + 1;
      if (j < fmt.size() && fmt[j] == '0') zero_ = true, ++j;
      std::size_t width_digits = 0;
      while (j < fmt.size() && std::isdigit(static_cast<unsigned char>(fmt[j]))) {
        width_ = width_ * 10 + (fmt[j] - '0');
        ++j;
        if (++width_digits > 2) throw bad("has too wide a field");
      }
      if (j >= fmt.size() || (fmt[j] != 'd' && fmt[j] != 'i' && fmt[j] != 'u'))
        throw bad("has a conversion other than an integer one");
      unsigned_ = fmt[j] == 'u';
      found = true;
      i = j;
    }
    if (!found) throw bad("has no conversion");
  }

  std::string format(const std::string& path, std::int64_t i) const {
    if (unsigned_ && i < 0)
      throw FileError(path, "data file: %u cannot format the negative index " + std::to_string(i));
    const bool negative = i < 0;
    // Digits of |i| without negating (INT64_MIN has no positive twin).
    std::string digits;
    std::uint64_t u =
        negative ? std::uint64_t(0) - static_cast<std::uint64_t>(i) : static_cast<std::uint64_t>(i);
    do digits.insert(digits.begin(), char('0' + u % 10));
    while ((u /= 10) != 0);
    std::string number = digits;
    const std::size_t width = static_cast<std::size_t>(width_);
    if (zero_) {
      const std::size_t room = width > (negative ? 1u : 0u) ? width - (negative ? 1u : 0u) : 0u;
      if (number.size() < room) number.insert(0, room - number.size(), '0');
      if (negative) number.insert(0, 1, '-');
    } else {
      if (negative) number.insert(0, 1, '-');
      if (number.size() < width) number.insert(0, width - number.size(), ' ');
    }
    return prefix_ + number + suffix_;
  }

 private:
  std::string prefix_, suffix_;
  bool zero_ = false, unsigned_ = false;
  int width_ = 0;
};

std::string count_text(__int128 n) {
  std::string out;
  do out.insert(out.begin(), char('0' + int(n % 10)));
  while ((n /= 10) != 0);
  return out;
}

std::vector<std::string> split(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  std::string tok;
  while (in >> tok) out.push_back(tok);
  return out;
}

// The most data files the sizes allow: one per slice of the axes above `subdim` (the dimension
// of the data in each file, by default one less than the volume's).
std::int64_t max_data_files(const std::array<std::int64_t, 3>& dims, std::int64_t subdim) {
  std::int64_t n = 1;
  for (std::int64_t a = subdim; a < 3; ++a) n *= dims[static_cast<std::size_t>(a)];
  return n;
}

// The data files of a detached header, in order. Their number is checked against the sizes
// before any name is made: a range of 2^63 files is refused at once, not looped through.
std::vector<std::string> data_files(const Header& h, const std::string& path,
                                    const std::array<std::int64_t, 3>& dims) {
  std::string spec = field(h, "data file", field(h, "datafile"));
  if (spec.empty()) return {};
  const std::string dir = dirname(path);
  std::vector<std::string> files;
  const auto tokens = split(spec);
  if (!tokens.empty() && tokens[0] == "LIST") {
    if (tokens.size() > 2)
      throw FileError(path, "data file: 'LIST' takes at most a subdimension, got '" + excerpt(spec) + "'");
    const std::int64_t subdim = tokens.size() == 2 ? parse_integer(path, "data file", tokens[1], 1, 3) : 2;
    const std::int64_t most = max_data_files(dims, subdim);
    if (static_cast<std::int64_t>(h.list_files.size()) > most)
      throw FileError(path, "data file: LIST names " + std::to_string(h.list_files.size()) +
                                " files, more than the " + std::to_string(most) + " the sizes allow");
    for (const auto& f : h.list_files) files.push_back(join_path(dir, f));
    if (files.empty()) throw FileError(path, "'data file: LIST' names no files");
    return files;
  }
  if (tokens.size() >= 4 && tokens[0].find('%') != std::string::npos) {
    if (tokens.size() > 5)
      throw FileError(
          path, "data file: '" + excerpt(spec) + "' has more than <pattern> <min> <max> <step> [<subdim>]");
    const SlicePattern pattern(path, spec, tokens[0]);
    constexpr std::int64_t kLo = std::numeric_limits<std::int64_t>::min(),
                           kHi = std::numeric_limits<std::int64_t>::max();
    const std::int64_t first = parse_integer(path, "data file", tokens[1], kLo, kHi);
    const std::int64_t last = parse_integer(path, "data file", tokens[2], kLo, kHi);
    const std::int64_t step = parse_integer(path, "data file", tokens[3], kLo, kHi);
    const std::int64_t subdim = tokens.size() == 5 ? parse_integer(path, "data file", tokens[4], 1, 3) : 2;
    const __int128 span = static_cast<__int128>(last) - first;
    if (step == 0 || (span != 0 && (span < 0) != (step < 0)))
      throw FileError(path, "data file: bad range in '" + excerpt(spec) +
                                "' (the step must be non-zero and lead from min to max)");
    const __int128 count = span / step + 1;
    const std::int64_t most = max_data_files(dims, subdim);
    if (count > most)
      throw FileError(path, "data file: '" + excerpt(spec) + "' names " + count_text(count) +
                                " files, more than the " + std::to_string(most) + " the sizes allow");
    for (std::int64_t k = 0; k < static_cast<std::int64_t>(count); ++k)
      files.push_back(join_path(
          dir, pattern.format(path, static_cast<std::int64_t>(first + static_cast<__int128>(k) * step))));
    return files;
  }
  return {join_path(dir, spec)};
}

}  // namespace

namespace {

Volume read_nrrd_file(const std::string& path) {
  const Header h = parse_header(path);
  const std::string type_name = lower(need(h, path, "type"));
  const auto type = nrrd_type(type_name);
  if (!type) throw FileError(path, "unsupported NRRD type '" + type_name + "'");
  const auto dimension = parse_numbers(path, "dimension", need(h, path, "dimension"));
  const auto sizes = parse_numbers(path, "sizes", need(h, path, "sizes"));
  if (dimension.size() != 1 || dimension[0] != 3 || sizes.size() != 3)
    throw FileError(path, "only 3-dimensional scalar volumes are supported (dimension: " +
                              need(h, path, "dimension") + ", sizes: " + need(h, path, "sizes") + ")");
  Volume vol;
  for (int a = 0; a < 3; ++a) vol.dims[a] = whole_dimension(path, "sizes", sizes[a]);
  check_dims(path, vol.dims);
  const std::string encoding = lower(need(h, path, "encoding"));
  const bool gzip = encoding == "gzip" || encoding == "gz";
  const bool ascii = encoding == "ascii" || encoding == "text" || encoding == "txt";
  if (!gzip && !ascii && encoding != "raw")
    throw FileError(path, "unsupported NRRD encoding '" + encoding + "' (raw, gzip and ascii are read)");
  const std::size_t tsize = value_type_size(*type);
  const std::string endian = lower(field(h, "endian", "little"));
  if (tsize > 1 && !ascii && endian != "little" && endian != "big")
    throw FileError(path, "unknown endian '" + endian + "'");
  const bool big = endian == "big";

  // Geometry.
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  if (h.fields.count("space directions")) {
    const auto dirs = parse_vectors(path, "space directions", field(h, "space directions"));
    if (dirs.size() != 3) throw FileError(path, "'space directions' needs 3 vectors");
    for (int a = 0; a < 3; ++a) {
      if (dirs[a].size() != 3) throw FileError(path, "'space directions' vectors need 3 components");
      for (int r = 0; r < 3; ++r) A(r, a) = dirs[a][r];
    }
  } else if (h.fields.count("spacings")) {
    const auto sp = parse_finite(path, "spacings", field(h, "spacings"));
    if (sp.size() != 3) throw FileError(path, "'spacings' needs 3 values");
    for (int a = 0; a < 3; ++a) A(a, a) = sp[a];
  }
  if (h.fields.count("space origin")) {
    const auto o = parse_vectors(path, "space origin", field(h, "space origin"));
    if (o.size() != 1 || o[0].size() != 3) throw FileError(path, "'space origin' needs one 3-vector");
    for (int r = 0; r < 3; ++r) A(r, 3) = o[0][r];
  }
  const double det = A.block<3, 3>(0, 0).determinant();
  if (!std::isfinite(det)) throw FileError(path, "space directions are too large to invert");
  if (std::abs(det) < 1e-12) throw FileError(path, "space directions are degenerate (zero or parallel axes)");
  vol.index_to_world = A;
  vol.original_type = *type;
  vol.source = path;
  const std::string space = lower(field(h, "space"));
  if (space == "left-posterior-superior" || space == "lps") vol.space = "LPS";
  if (space == "right-anterior-superior" || space == "ras") vol.space = "RAS";
  for (const auto& c : h.comments)
    if (c.find("Hounsfield") != std::string::npos) vol.units = "HU";

  // Data.
  const std::size_t count = vol.voxel_count();
  const std::size_t bytes = static_cast<std::size_t>(
      checked_mul(path, static_cast<std::int64_t>(count), static_cast<std::int64_t>(tsize), "the data size"));
  const auto files = data_files(h, path, vol.dims);
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  const std::int64_t line_skip =
      parse_integer(path, "line skip", field(h, "line skip", field(h, "lineskip", "0")), 0, kMax);
  const std::int64_t byte_skip =
      parse_integer(path, "byte skip", field(h, "byte skip", field(h, "byteskip", "0")), -1, kMax);
  std::vector<std::pair<std::string, std::int64_t>> parts;  // file, offset
  if (files.empty()) {
    if (h.data_offset < 0) throw FileError(path, "NRRD header has no data and no 'data file'");
    parts.emplace_back(path, h.data_offset);
  } else {
    std::error_code ec;
    for (const auto& f : files) {
      if (!std::filesystem::exists(f, ec)) throw FileError(path, "detached data file '" + f + "' not found");
      parts.emplace_back(f, 0);
    }
  }
  if (count % parts.size() != 0)
    throw FileError(path, std::to_string(parts.size()) + " data files do not divide " +
                              std::to_string(count) + " samples evenly");
  const std::size_t per_part = bytes / parts.size();
  // Before allocating: each part must be long enough for its share (raw bytes, at least one
  // character per ascii sample, what deflate could hold).
  std::int64_t largest_part = 0;
  for (const auto& [file, offset] : parts) {
    const std::int64_t avail = file_size(file) - offset;
    largest_part = std::max(largest_part, avail);
    const std::int64_t share = static_cast<std::int64_t>(ascii ? per_part / tsize : per_part);
    if (gzip) check_inflatable(file, avail, share);
    else if (avail < share)
      throw FileError(file, "data is truncated: the header needs " + std::to_string(share) +
                                (ascii ? " samples" : " bytes") + ", the file has " +
                                std::to_string(std::max<std::int64_t>(avail, 0)) + " bytes");
  }
  // The volume, and what one part needs while it is decoded (its bytes; gzip: also the stream).
  const std::int64_t decode = ascii ? 0 : static_cast<std::int64_t>(per_part) + (gzip ? largest_part : 0);
  check_volume_memory(path, vol.dims, decode);
  vol.values.resize(count);
  std::size_t done = 0;
  for (auto& [file, offset] : parts) {
    const std::int64_t fsize = file_size(file);
    std::int64_t off = offset;
    if (line_skip > 0) {
      const std::string head = read_file(file, off, std::min<std::int64_t>(fsize - off, 1 << 20));
      std::size_t p = 0;
      for (std::int64_t l = 0; l < line_skip; ++l) {
        p = head.find('\n', p);
        if (p == std::string::npos) throw FileError(file, "fewer lines than 'line skip'");
        ++p;
      }
      off += static_cast<std::int64_t>(p);
    }
    const std::size_t n = per_part / tsize;
    if (ascii) {
      std::ifstream in(file);
      in.seekg(off);
      for (std::size_t i = 0; i < n; ++i) {
        double v;
        if (!(in >> v)) {
          in.clear();
          std::string tok;
          throw FileError(file, (in >> tok) ? "bad ascii sample '" + tok + "'"
                                            : "ascii data is truncated: expected " +
                                                  std::to_string(n) + " samples, got " + std::to_string(i));
        }
        vol.values[done + i] = static_cast<float>(v);
        if (in.peek() == ',') in.get();
      }
    } else if (gzip) {
      const std::string z = read_file(file, off);
      const std::string raw = inflate(z, per_part, file);
      decode_samples(raw.data(), n, *type, big, vol.values.data() + done);
    } else {
      std::int64_t avail = fsize - off;
      if (byte_skip == -1) off = fsize - static_cast<std::int64_t>(per_part);
      else
        off = checked_add(file, off, byte_skip, "byte skip");
      avail = fsize - off;
      if (avail < static_cast<std::int64_t>(per_part))
        throw FileError(file, "data is truncated: the header needs " + std::to_string(per_part) +
                                  " bytes, the file has " + std::to_string(std::max<std::int64_t>(avail, 0)));
      if (avail > static_cast<std::int64_t>(per_part))
        throw FileError(file, "data length disagrees with the header: " + std::to_string(avail) +
                                  " bytes for " + std::to_string(per_part) + " expected");
      const std::string raw = read_file(file, off, static_cast<std::int64_t>(per_part));
      decode_samples(raw.data(), n, *type, big, vol.values.data() + done);
    }
    done += n;
  }
  return vol;
}

}  // namespace

Volume read_nrrd(const std::string& path) {
  return guard_reader(path, [&] { return read_nrrd_file(path); });
}

void write_nrrd(const std::string& path, const Volume& vol) {
  if (vol.values.size() != vol.voxel_count()) throw Error("write_nrrd: volume values and dims disagree");
  write_atomically(path, [&](const std::string& tmp) {
    std::ostringstream hdr;
    hdr.precision(17);
    const auto& A = vol.index_to_world;
    hdr << "NRRD0004\n# written by sinew\ntype: float\ndimension: 3\nspace dimension: 3\n"
        << "sizes: " << vol.dims[0] << " " << vol.dims[1] << " " << vol.dims[2] << "\n"
        << "space directions:";
    for (int a = 0; a < 3; ++a) hdr << " (" << A(0, a) << "," << A(1, a) << "," << A(2, a) << ")";
    hdr << "\nspace origin: (" << A(0, 3) << "," << A(1, 3) << "," << A(2, 3) << ")\n"
        << "kinds: domain domain domain\nendian: little\nencoding: gzip\n";
    if (vol.units == "HU") hdr << "# values in Hounsfield units\n";
    hdr << "\n";
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw FileError(path, "cannot open for writing");
    out << hdr.str();
    out.close();
    if (!out) throw FileError(path, "write failed (disk full?)");
    gzFile gz = gzopen(tmp.c_str(), "ab6");
    if (!gz) throw FileError(path, "cannot open for gzip writing");
    const char* data = reinterpret_cast<const char*>(vol.values.data());
    std::size_t left = vol.values.size() * sizeof(float);
    while (left > 0) {
      const unsigned chunk = static_cast<unsigned>(std::min<std::size_t>(left, 1u << 30));
      if (gzwrite(gz, data, chunk) != static_cast<int>(chunk)) {
        gzclose(gz);
        throw FileError(path, "write failed (disk full?)");
      }
      data += chunk;
      left -= chunk;
    }
    if (gzclose(gz) != Z_OK) throw FileError(path, "write failed while closing");
  });
}

}  // namespace sinew
