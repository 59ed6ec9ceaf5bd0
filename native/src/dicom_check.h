#pragma once
// A structural check of DICOM files before GDCM reads them; not public API.
//
// GDCM asserts on malformed input (a data element cut off by the end of the file, an undefined
// length on a VR that cannot have one, an item outside a sequence, an odd length inside an
// item, ...): the assert aborts the whole process, Blender included, and GDCM also throws a bare
// `const char*` in places. So a file's data elements are walked here first, in the order and
// with the rules GDCM reads them by (the transfer syntax of the file meta group, GDCM's length
// fix-ups for known broken writers), with every length checked against the bytes that hold it:
// only a file whose structure is sound reaches GDCM.
#include <string>

namespace sinew::detail {

struct DicomCheck {
  bool dicom = false;   // a Part 10 file, or a bare data set GDCM would take for DICOM
  std::string problem;  // empty when the structure is sound
};

// Walks `file` as GDCM will read it (the whole file, pixel data included; a deflated data set
// is inflated within the memory limit). A file without the "DICM" preamble counts as DICOM only
// when it starts like one in the way GDCM guesses (group 0002, or group 0008 in either VR form).
DicomCheck check_dicom_structure(const std::string& file);

}  // namespace sinew::detail
