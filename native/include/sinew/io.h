#pragma once
#include <sinew/volume.h>

#include <map>
#include <string>
#include <vector>

namespace sinew {

// Reads any supported CT file or DICOM series folder, chosen by extension / folder.
Volume read_volume(const std::string& path);

Volume read_nrrd(const std::string& path);        // .nrrd, .nhdr (raw, gzip; detached data)
Volume read_metaimage(const std::string& path);   // .mhd (+ .raw / .zraw), .mha
Volume read_nifti(const std::string& path);       // .nii, .nii.gz, .hdr/.img (RAS world, mm)
Volume read_slc(const std::string& path);         // VTK SLC (8-bit, raw or run-length)
// A folder holding one DICOM series, or one DICOM file (LPS world; HU when Modality is CT).
// A folder of several series, or of slices that are not evenly spaced, is an error.
Volume read_dicom_series(const std::string& path);

// Headerless samples with the layout given explicitly.
struct RawLayout {
  std::array<std::int64_t, 3> dims{0, 0, 0};
  ValueType type = ValueType::Int16;
  bool big_endian = false;
  std::int64_t header_bytes = 0;
  Eigen::Vector3d spacing{1, 1, 1};
  Eigen::Vector3d origin{0, 0, 0};
};
Volume read_raw(const std::string& path, const RawLayout& layout);

// A float grid of a VDB file (the first float grid when grid is empty); a grid named
// explicitly may also be an Int32 grid (a label grid), read as float region ids.
Volume read_vdb(const std::string& path, const std::string& grid = "");

// What a written grid holds, which sets its value type and OpenVDB grid class the way
// OpenVDB's tools and Houdini expect them.
enum class GridKind {
  Scalar,  // float values of no class OpenVDB names (the CT in HU): class unknown
  Fog,     // densities 0..1 over a 0 background: class fog volume
  Label,   // region ids: an Int32 grid, values rounded (class unknown: OpenVDB has none for ids)
  Mask,    // one region of a label volume: 1 where the value rounds to `region`, else 0 (class fog)
};

// One named grid of a VDB file to write; values equal to `background` are left inactive.
struct VdbGrid {
  std::string name;
  const Volume* volume;
  float background = 0.0f;
  GridKind kind = GridKind::Scalar;
  int region = 0;  // Mask: the region id
};
// Writes all grids with the volume's affine, times `world_scale`, as their transform,
// atomically (temp file then rename). world_scale 0.001 turns millimetres into the metres of
// Houdini and Blender scenes. Metadata strings go on the file.
void write_vdb(const std::string& path, const std::vector<VdbGrid>& grids,
               const std::map<std::string, std::string>& metadata = {}, double world_scale = 1.0);

void write_nrrd(const std::string& path, const Volume& volume);  // float, gzip, atomic

}  // namespace sinew
