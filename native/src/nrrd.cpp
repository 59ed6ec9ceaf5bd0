// NRRD / NHDR reader and writer (http://teem.sourceforge.net/nrrd/format.html): attached or
// detached data (single file, printf-style file list, LIST), raw, gzip and ascii encodings,
// every scalar type, both byte orders, space directions / spacings and space origin.
#include "io_detail.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <zlib.h>
#include <Eigen/LU>

#include <cmath>
#include <cstdio>
#include <filesystem>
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
    if (text[i] != '(') throw FileError(path, "field '" + field + "' is malformed: " + text);
    const auto close = text.find(')', i);
    if (close == std::string::npos) throw FileError(path, "field '" + field + "' misses ')'");
    std::string inner = text.substr(i + 1, close - i - 1);
    for (char& c : inner) if (c == ',') c = ' ';
    out.push_back(parse_numbers(path, field, inner));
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
    if (c == std::string::npos) throw FileError(path, "malformed NRRD header line: '" + line + "'");
    const std::string key = lower(trim(line.substr(0, c)));
    const std::string value = trim(line.substr(c + 2));
    h.fields[key] = value;
    if ((key == "data file" || key == "datafile") && value.rfind("LIST", 0) == 0) in_list = true;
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

// The data files of a detached header, in order.
std::vector<std::string> data_files(const Header& h, const std::string& path) {
  std::string spec = field(h, "data file", field(h, "datafile"));
  if (spec.empty()) return {};
  const std::string dir = dirname(path);
  std::vector<std::string> files;
  if (spec.rfind("LIST", 0) == 0) {
    for (const auto& f : h.list_files) files.push_back(join_path(dir, f));
    if (files.empty()) throw FileError(path, "'data file: LIST' names no files");
    return files;
  }
  std::istringstream in(spec);
  std::string fmt;
  in >> fmt;
  long long first, last, step;
  if (fmt.find('%') != std::string::npos && (in >> first >> last >> step)) {
    if (step == 0 || (last - first) / step < 0 || (last - first) / step > 1000000)
      throw FileError(path, "bad data file range in '" + spec + "'");
    for (long long i = first; step > 0 ? i <= last : i >= last; i += step) {
      char name[4096];
      std::snprintf(name, sizeof name, fmt.c_str(), i);
      files.push_back(join_path(dir, name));
    }
    return files;
  }
  return {join_path(dir, spec)};
}

}  // namespace

Volume read_nrrd(const std::string& path) {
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
  for (int a = 0; a < 3; ++a) {
    if (sizes[a] != std::floor(sizes[a])) throw FileError(path, "sizes must be whole numbers");
    vol.dims[a] = static_cast<std::int64_t>(sizes[a]);
  }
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
    const auto sp = parse_numbers(path, "spacings", field(h, "spacings"));
    if (sp.size() != 3) throw FileError(path, "'spacings' needs 3 values");
    for (int a = 0; a < 3; ++a) A(a, a) = std::isfinite(sp[a]) ? sp[a] : 1.0;
  }
  if (h.fields.count("space origin")) {
    const auto o = parse_vectors(path, "space origin", field(h, "space origin"));
    if (o.size() != 1 || o[0].size() != 3) throw FileError(path, "'space origin' needs one 3-vector");
    for (int r = 0; r < 3; ++r) A(r, 3) = o[0][r];
  }
  if (std::abs(A.block<3, 3>(0, 0).determinant()) < 1e-12)
    throw FileError(path, "space directions are degenerate (zero or parallel axes)");
  vol.index_to_world = A;
  vol.original_type = *type;
  vol.source = path;
  for (const auto& c : h.comments)
    if (c.find("Hounsfield") != std::string::npos) vol.units = "HU";

  // Data.
  const std::size_t count = vol.voxel_count();
  const std::size_t bytes = count * tsize;
  const auto files = data_files(h, path);
  std::int64_t line_skip = std::stoll(field(h, "line skip", field(h, "lineskip", "0")));
  std::int64_t byte_skip = std::stoll(field(h, "byte skip", field(h, "byteskip", "0")));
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
  for (const auto& [file, offset] : parts) {
    const std::int64_t avail = file_size(file) - offset;
    const std::int64_t share = static_cast<std::int64_t>(ascii ? per_part / tsize : per_part);
    if (gzip) check_inflatable(file, avail, share);
    else if (avail < share)
      throw FileError(file, "data is truncated: the header needs " + std::to_string(share) +
                                (ascii ? " samples" : " bytes") + ", the file has " +
                                std::to_string(std::max<std::int64_t>(avail, 0)) + " bytes");
  }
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
      else off += byte_skip;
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
