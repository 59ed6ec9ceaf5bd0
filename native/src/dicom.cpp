// DICOM series reader through GDCM (which decodes JPEG 2000 and the other compressed transfer
// syntaxes): one folder holding exactly one series, or one file. Slices are sorted along the
// slice normal, the slice step comes from ImagePositionPatient (not SliceThickness), and
// RescaleSlope/Intercept are applied per slice. World coordinates are DICOM patient space (LPS).
#include "io_detail.h"

#include "dicom_check.h"

#include <sinew/error.h>
#include <sinew/io.h>
#include <sinew/memory.h>

#include <gdcmAttribute.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmTrace.h>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <set>
#include <stdexcept>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

namespace sinew {

using namespace detail;
namespace fs = std::filesystem;

namespace {

// What the sorting and the affine need from one file's header.
struct Slice {
  std::string file;
  std::string series_uid;
  std::string modality;
  Eigen::Vector3d position{0, 0, 0};  // ImagePositionPatient: centre of the first pixel
  Eigen::Vector3d row_dir{1, 0, 0};   // direction of increasing column index (image x)
  Eigen::Vector3d col_dir{0, 1, 0};   // direction of increasing row index (image y)
  double x_spacing = 1, y_spacing = 1;
  std::int64_t columns = 0, rows = 0, frames = 1;
  double slope = 1, intercept = 0;
  double thickness = 0;
};

std::string text(const gdcm::DataSet& ds, std::uint16_t group, std::uint16_t element) {
  const gdcm::Tag tag(group, element);
  if (!ds.FindDataElement(tag)) return "";
  const gdcm::ByteValue* bv = ds.GetDataElement(tag).GetByteValue();
  if (!bv) return "";
  std::string s(bv->GetPointer(), bv->GetLength());
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return trim(s);
}

// A decimal-string attribute with `count` values ("a\b\c"); empty when absent.
std::vector<double> decimals(const std::string& file, const gdcm::DataSet& ds, std::uint16_t group,
                             std::uint16_t element, const char* name, std::size_t count) {
  std::string s = text(ds, group, element);
  if (s.empty()) return {};
  std::replace(s.begin(), s.end(), '\\', ' ');
  auto v = parse_numbers(file, name, s);
  if (v.size() != count)
    throw FileError(file, std::string("DICOM ") + name + " needs " + std::to_string(count) + " values");
  for (double x : v)
    if (!std::isfinite(x)) throw FileError(file, std::string("DICOM ") + name + " is not finite");
  return v;
}

// The image pixel module's single unsigned 16-bit attributes that GDCM reads into an Attribute
// (here and when decoding): GDCM asserts, and so aborts the process, on one whose VR is not US
// or whose value is no two bytes, so each present one is checked first.
struct UnsignedShortTag {
  std::uint16_t element;
  const char* name;
};
constexpr UnsignedShortTag kPixelModuleShorts[] = {
    {0x0002, "SamplesPerPixel"}, {0x0006, "PlanarConfiguration"}, {0x0010, "Rows"},
    {0x0011, "Columns"},         {0x0100, "BitsAllocated"},       {0x0101, "BitsStored"},
    {0x0102, "HighBit"},         {0x0103, "PixelRepresentation"}};

void check_pixel_module_shorts(const std::string& file, const gdcm::DataSet& ds) {
  const gdcm::VR us(gdcm::VR::US);
  for (const auto& [element, name] : kPixelModuleShorts) {
    const gdcm::Tag tag(0x0028, element);
    if (!ds.FindDataElement(tag)) continue;
    const gdcm::DataElement& de = ds.GetDataElement(tag);
    if (de.IsEmpty()) continue;
    const gdcm::ByteValue* bv = de.GetByteValue();
    if (!(de.GetVR() == gdcm::VR::INVALID || us.Compatible(de.GetVR())) || !bv || bv->GetLength() != 2)
      throw FileError(file, std::string("corrupt DICOM file: ") + name + " is not one unsigned 16-bit value");
  }
}

// The header of one file, without its pixel data; nullopt for files that are no DICOM image.
std::optional<Slice> read_slice_header(const std::string& file) {
  const DicomCheck check = check_dicom_structure(file);
  if (!check.dicom && !ends_with(lower(file), ".dcm")) return std::nullopt;  // a README, a thumbnail
  if (!check.dicom) throw FileError(file, "not a DICOM file");
  if (!check.problem.empty()) throw FileError(file, "corrupt DICOM file: " + check.problem);
  gdcm::Reader reader;
  reader.SetFileName(file.c_str());
  const gdcm::Tag pixel_data(0x7fe0, 0x0010);
  if (!reader.ReadUpToTag(pixel_data, {pixel_data}))  // stops at the pixel data's value
    throw FileError(file, "cannot read the DICOM header (corrupt or truncated file)");
  const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  if (!ds.FindDataElement(gdcm::Tag(0x0028, 0x0010)) || !ds.FindDataElement(gdcm::Tag(0x0028, 0x0011)))
    return std::nullopt;  // DICOMDIR, structured reports and other non-images
  check_pixel_module_shorts(file, ds);
  // GDCM's decoder asserts SamplesPerPixel <= 4 (in the library, so in every build): refuse
  // any but grayscale here, before it reads the image.
  gdcm::Attribute<0x0028, 0x0002> samples{1};
  samples.SetFromDataSet(ds);
  if (samples.GetValue() != 1)
    throw FileError(file, "colour DICOM images are not supported (SamplesPerPixel " +
                              std::to_string(samples.GetValue()) + ")");
  Slice s;
  s.file = file;
  gdcm::Attribute<0x0028, 0x0010> rows;
  gdcm::Attribute<0x0028, 0x0011> columns;
  rows.SetFromDataSet(ds);
  columns.SetFromDataSet(ds);
  s.rows = rows.GetValue();
  s.columns = columns.GetValue();
  if (s.rows < 1 || s.columns < 1)
    throw FileError(file, "DICOM Rows and Columns must be positive, got " + std::to_string(s.rows) + "x" +
                              std::to_string(s.columns));
  const std::string frames = text(ds, 0x0028, 0x0008);
  if (!frames.empty()) {
    const auto n = parse_numbers(file, "NumberOfFrames", frames);
    if (n.size() != 1) throw FileError(file, "bad DICOM NumberOfFrames '" + excerpt(frames, 40) + "'");
    s.frames = whole_number(file, "NumberOfFrames", n[0], 1, kMaxVoxels / (s.rows * s.columns), "frames");
  }
  s.series_uid = text(ds, 0x0020, 0x000e);
  s.modality = text(ds, 0x0008, 0x0060);
  const auto ipp = decimals(file, ds, 0x0020, 0x0032, "ImagePositionPatient", 3);
  if (!ipp.empty()) s.position = {ipp[0], ipp[1], ipp[2]};
  const auto iop = decimals(file, ds, 0x0020, 0x0037, "ImageOrientationPatient", 6);
  if (!iop.empty()) {
    s.row_dir = Eigen::Vector3d(iop[0], iop[1], iop[2]);
    s.col_dir = Eigen::Vector3d(iop[3], iop[4], iop[5]);
    if (s.row_dir.norm() < 1e-6 || s.col_dir.norm() < 1e-6 ||
        s.row_dir.normalized().cross(s.col_dir.normalized()).norm() < 1e-3)
      throw FileError(file, "DICOM ImageOrientationPatient is degenerate");
    s.row_dir.normalize();
    s.col_dir.normalize();
  }
  // PixelSpacing is "between rows \ between columns", i.e. y then x.
  const auto ps = decimals(file, ds, 0x0028, 0x0030, "PixelSpacing", 2);
  if (!ps.empty()) {
    s.y_spacing = ps[0];
    s.x_spacing = ps[1];
    if (!(s.x_spacing > 0 && s.y_spacing > 0)) throw FileError(file, "DICOM PixelSpacing must be positive");
  }
  const auto slope = decimals(file, ds, 0x0028, 0x1053, "RescaleSlope", 1);
  if (!slope.empty() && slope[0] != 0) s.slope = slope[0];
  const auto intercept = decimals(file, ds, 0x0028, 0x1052, "RescaleIntercept", 1);
  if (!intercept.empty()) s.intercept = intercept[0];
  const auto thickness = decimals(file, ds, 0x0018, 0x0050, "SliceThickness", 1);
  if (!thickness.empty()) s.thickness = thickness[0];
  // GDCM pads native pixel data that stops early ("use file at own risk"): refuse it here,
  // where the reader stands at the pixel data's value.
  const gdcm::TransferSyntax syntax = reader.GetFile().GetHeader().GetDataSetTransferSyntax();
  if (!syntax.IsEncapsulated() && syntax != gdcm::TransferSyntax::DeflatedExplicitVRLittleEndian) {
    gdcm::Attribute<0x0028, 0x0100> bits_allocated;
    bits_allocated.SetFromDataSet(ds);
    const std::int64_t needed = s.rows * s.columns * s.frames * std::int64_t(bits_allocated.GetValue()) / 8;
    const std::int64_t left = file_size(file) - static_cast<std::int64_t>(reader.GetStreamCurrentPosition());
    if (left < needed)
      throw FileError(file, "file is truncated: the pixel data needs " + std::to_string(needed) +
                                " bytes, " + std::to_string(std::max<std::int64_t>(left, 0)) + " are left");
  }
  return s;
}

std::optional<ValueType> gdcm_type(gdcm::PixelFormat::ScalarType t) {
  switch (t) {
    case gdcm::PixelFormat::UINT8: return ValueType::UInt8;
    case gdcm::PixelFormat::INT8: return ValueType::Int8;
    case gdcm::PixelFormat::UINT16: return ValueType::UInt16;
    case gdcm::PixelFormat::INT16: return ValueType::Int16;
    case gdcm::PixelFormat::UINT32: return ValueType::UInt32;
    case gdcm::PixelFormat::INT32: return ValueType::Int32;
    case gdcm::PixelFormat::FLOAT32: return ValueType::Float32;
    case gdcm::PixelFormat::FLOAT64: return ValueType::Float64;
    default: return std::nullopt;
  }
}

// Decodes one file's pixels into `out` (rows*columns*frames values), rescaled to its
// RescaleSlope/Intercept. Returns the stored sample type.
ValueType decode_pixels(const Slice& s, float* out) {
  gdcm::ImageReader reader;
  reader.SetFileName(s.file.c_str());
  if (!reader.Read()) throw FileError(s.file, "cannot read the DICOM image (corrupt or truncated file)");
  // (The file passed check_structure in read_slice_header.)
  const gdcm::Image& image = reader.GetImage();
  const gdcm::PixelFormat& pf = image.GetPixelFormat();
  if (pf.GetSamplesPerPixel() != 1) throw FileError(s.file, "colour DICOM images are not supported");
  const auto type = gdcm_type(pf.GetScalarType());
  if (!type) throw FileError(s.file, "unsupported DICOM pixel format (BitsAllocated " +
                                         std::to_string(pf.GetBitsAllocated()) + ")");
  const std::size_t count = static_cast<std::size_t>(s.rows * s.columns * s.frames);
  if (image.GetDimension(0) != s.columns || image.GetDimension(1) != s.rows ||
      image.GetBufferLength() != count * value_type_size(*type))
    throw FileError(s.file, "DICOM pixel data disagrees with Rows, Columns and NumberOfFrames");
  check_allocation(image.GetBufferLength(), "the decoded pixel data", s.file);
  std::vector<char> buffer(image.GetBufferLength());
  if (!image.GetBuffer(buffer.data())) throw FileError(s.file, "cannot decode the DICOM pixel data");
  // GDCM hands out samples in the machine's byte order.
  decode_samples(buffer.data(), count, *type, __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__, out);
  // Bits above BitsStored may hold overlays or lack the sign: keep only the stored bits.
  const int stored = pf.GetBitsStored(), allocated = pf.GetBitsAllocated();
  if (stored < allocated && allocated <= 32 && *type != ValueType::Float32 &&
      *type != ValueType::Float64) {
    const bool is_signed = pf.GetPixelRepresentation() == 1;
    const std::int64_t span = std::int64_t(1) << stored;
    for (std::size_t i = 0; i < count; ++i) {
      std::int64_t v = static_cast<std::int64_t>(out[i]) & (span - 1);
      if (is_signed && v >= span / 2) v -= span;
      out[i] = static_cast<float>(v);
    }
  }
  if (s.slope != 1 || s.intercept != 0)
    for (std::size_t i = 0; i < count; ++i) out[i] = static_cast<float>(s.slope * out[i] + s.intercept);
  return *type;
}

std::string short_name(const std::string& file) { return fs::path(file).filename().string(); }

// GDCM asserts on many malformed images deep inside its decoder, in the library itself (so in
// every build), and an assert aborts the whole process: Python, the CLI, Blender. No check
// beforehand reaches them all, so the pixels are decoded in a child process into memory shared
// with it; a child that dies ends in a FileError naming the file it was decoding.
ValueType decode_series_in_child(const std::vector<Slice>& slices, std::size_t per_file, float* out) {
  struct Report {
    int status = -1;  // 0: decoded, 1: error with a message; stays -1 when the child dies
    std::size_t slice = 0;
    ValueType type = ValueType::Float32;
    char message[2048] = {};
  };
  const std::size_t bytes = slices.size() * per_file * sizeof(float);
  void* mem = mmap(nullptr, sizeof(Report) + bytes, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (mem == MAP_FAILED) throw FileError(slices.front().file, "not enough memory to decode the DICOM pixel data");
  struct Unmap {
    void* p;
    std::size_t n;
    ~Unmap() { munmap(p, n); }
  } unmap{mem, sizeof(Report) + bytes};
  auto* report = new (mem) Report;
  auto* values = reinterpret_cast<float*>(static_cast<char*>(mem) + sizeof(Report));
  const pid_t pid = fork();
  if (pid < 0) throw FileError(slices.front().file, "cannot start the DICOM decoder process");
  if (pid == 0) {  // the child: decode, report, and leave without running any exit handler
    // It speaks through its report only: GDCM's assert message is no message for the user.
    if (const int null = open("/dev/null", O_WRONLY); null >= 0) dup2(null, STDERR_FILENO);
    try {
      for (std::size_t k = 0; k < slices.size(); ++k) {
        report->slice = k;
        report->type = decode_pixels(slices[k], values + k * per_file);
      }
      report->status = 0;
    } catch (const FileError& e) {
      const std::string prefix = printable(e.path()) + ": ", what = e.what();
      std::snprintf(report->message, sizeof report->message, "%s",
                    what.compare(0, prefix.size(), prefix) == 0 ? what.c_str() + prefix.size() : what.c_str());
      report->status = 1;
    } catch (const std::exception& e) {  // gdcm::Exception and the like
      std::snprintf(report->message, sizeof report->message, "cannot read the DICOM data: %s", e.what());
      report->status = 1;
    } catch (...) {  // GDCM also throws bare strings
      std::snprintf(report->message, sizeof report->message, "cannot read the DICOM data (corrupt file)");
      report->status = 1;
    }
    _exit(0);
  }
  int wstatus = 0;
  while (waitpid(pid, &wstatus, 0) < 0 && errno == EINTR) {
  }  // (ECHILD where SIGCHLD is ignored: the report still tells)
  const std::string& file = slices[std::min(report->slice, slices.size() - 1)].file;
  if (report->status == 1) throw FileError(file, report->message);
  if (report->status != 0)
    throw FileError(file, "the DICOM decoder (GDCM) failed on this image (corrupt or unsupported pixel data)");
  std::memcpy(out, values, bytes);
  return report->type;
}

Volume read_dicom_series_unguarded(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw FileError(path, "file not found");
  std::vector<Slice> slices;
  if (fs::is_directory(path, ec)) {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(path, ec))
      if (e.is_regular_file(ec)) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    for (const auto& f : files)
      if (auto s = read_slice_header(f)) slices.push_back(std::move(*s));
    if (slices.empty()) throw FileError(path, "the folder holds no DICOM images (subfolders are not searched)");
  } else {
    auto s = read_slice_header(path);
    if (!s) throw FileError(path, "not a DICOM image");
    slices.push_back(std::move(*s));
  }

  std::set<std::string> series;
  for (const auto& s : slices) series.insert(s.series_uid);
  if (series.size() > 1) {
    std::string uids;
    for (const auto& u : series) uids += (uids.empty() ? "" : ", ") + (u.empty() ? "(none)" : u);
    throw FileError(path, "the folder holds " + std::to_string(series.size()) +
                              " DICOM series (SeriesInstanceUID " + uids +
                              "); put each series in its own folder");
  }
  const Slice first = slices.front();  // a copy: the sort below reorders slices
  for (const auto& s : slices) {
    if (s.frames > 1 && slices.size() > 1)
      throw FileError(s.file, "a series of multi-frame DICOM files is not supported");
    if (s.rows != first.rows || s.columns != first.columns)
      throw FileError(s.file, "image size " + std::to_string(s.columns) + "x" + std::to_string(s.rows) +
                                  " differs from the series' " + std::to_string(first.columns) + "x" +
                                  std::to_string(first.rows));
    if ((s.row_dir - first.row_dir).norm() > 1e-4 || (s.col_dir - first.col_dir).norm() > 1e-4)
      throw FileError(s.file, "ImageOrientationPatient differs from the rest of the series");
    if (std::abs(s.x_spacing - first.x_spacing) > 1e-4 * first.x_spacing ||
        std::abs(s.y_spacing - first.y_spacing) > 1e-4 * first.y_spacing)
      throw FileError(s.file, "PixelSpacing differs from the rest of the series");
  }

  // Sort along the slice normal; the step between neighbours must be one constant vector.
  const Eigen::Vector3d normal = first.row_dir.cross(first.col_dir).normalized();
  std::sort(slices.begin(), slices.end(),
            [&](const Slice& a, const Slice& b) { return a.position.dot(normal) < b.position.dot(normal); });
  const std::int64_t nz = slices.size() > 1 ? static_cast<std::int64_t>(slices.size()) : first.frames;
  Eigen::Vector3d step = normal * (first.thickness > 0 ? first.thickness : 1.0);
  if (slices.size() > 1) {
    step = (slices.back().position - slices.front().position) / double(slices.size() - 1);
    std::size_t widest = 1;
    bool uneven = false;
    for (std::size_t k = 1; k < slices.size(); ++k) {
      const Eigen::Vector3d gap = slices[k].position - slices[k - 1].position;
      if (gap.dot(normal) < 1e-3)
        throw FileError(path, "two slices lie at the same position (" + short_name(slices[k - 1].file) +
                                  ", " + short_name(slices[k].file) + ")");
      uneven = uneven || (gap - step).norm() > 0.01 * step.norm();
      if (gap.norm() > (slices[widest].position - slices[widest - 1].position).norm()) widest = k;
    }
    if (uneven)
      throw FileError(path, "slices are not evenly spaced (a gap or missing slices): " +
                                short_name(slices[widest - 1].file) + " and " +
                                short_name(slices[widest].file) + " are " +
                                std::to_string((slices[widest].position - slices[widest - 1].position).norm()) +
                                " mm apart, the mean step is " + std::to_string(step.norm()) + " mm");
  }

  Volume vol;
  vol.dims = {first.columns, first.rows, nz};
  check_dims(path, vol.dims);
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  A.block<3, 1>(0, 0) = first.row_dir * first.x_spacing;
  A.block<3, 1>(0, 1) = first.col_dir * first.y_spacing;
  A.block<3, 1>(0, 2) = step;
  A.block<3, 1>(0, 3) = slices.front().position;
  vol.index_to_world = A;
  vol.units = first.modality == "CT" ? "HU" : "";
  vol.source = path;
  vol.space = "LPS";
  const std::size_t per_file = static_cast<std::size_t>(first.columns * first.rows * first.frames);
  // The volume twice (the decoder's shared copy), and one file's decoded samples (at most 8
  // bytes each) while it is converted.
  check_volume_memory(path, vol.dims, static_cast<std::int64_t>(vol.voxel_count() * 4 + per_file * 8));
  vol.values.resize(vol.voxel_count());
  vol.original_type = decode_series_in_child(slices, per_file, vol.values.data());
  return vol;
}

}  // namespace

Volume read_dicom_series(const std::string& path) {
  // Every GDCM failure becomes a FileError (guard_reader); its own console chatter only confuses.
  [[maybe_unused]] static const bool quiet = (gdcm::Trace::WarningOff(), gdcm::Trace::ErrorOff(), true);
  return guard_reader(path, [&] { return read_dicom_series_unguarded(path); }, "cannot read the DICOM data");
}

}  // namespace sinew
