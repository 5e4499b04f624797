// PCD (v0.7: ascii, binary, binary_compressed) and PLY (ascii, binary little / big endian)
// point files, read and written without PCL, so that what reads frames and models (the
// client, the evaluator) links no point cloud library. Values are kept as the file types
// them; callers pick fields by name. Every malformed header, size or index is
// INVALID_ARGUMENT naming the file, never a crash.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

/// One field of a point record: PCD's FIELDS / SIZE / TYPE / COUNT, or a PLY scalar property.
struct PointField {
  std::string name;
  char type = 'F';    ///< 'F' float, 'I' signed, 'U' unsigned
  int size = 4;       ///< bytes per value: 1, 2, 4 or 8
  int count = 1;      ///< values per point
  size_t offset = 0;  ///< within the record, bytes
};

/// Points as records of `point_step` bytes, little endian, row-major (`width` x `height`).
struct PointTable {
  std::vector<PointField> fields;
  size_t point_step = 0;
  uint32_t width = 0, height = 1;
  std::vector<uint8_t> data;
  /// PCD VIEWPOINT's translation (where the sensor was); zero for PLY.
  Vec3f viewpoint = Vec3f::Zero();

  size_t size() const { return static_cast<size_t>(width) * height; }
  const PointField* Find(const std::string& name) const;
  /// Value `k` of field `f` of point `i`, converted to double.
  double Get(const PointField& f, size_t i, int k = 0) const;
  /// The 4 raw bytes of field `f` of point `i` (PCD's packed rgb / rgba), as an integer.
  uint32_t Bits32(const PointField& f, size_t i) const;
  /// PCD's packed colour field (rgb, else rgba, 4 bytes), or nullptr.
  const PointField* PackedColour() const;
  /// The colour of point `i` from a packed field (0x00RRGGBB in its low bytes).
  Rgb8 Colour(const PointField& packed, size_t i) const;
  /// Appends a field at the end of the record (call before filling `data`).
  void AddField(const std::string& name, char type, int size, int count = 1);
};

/// A PLY file's vertex element (as a table) and its faces (vertex indices, any arity).
struct PlyData {
  PointTable vertices;
  std::vector<std::vector<int32_t>> faces;
  /// The header's comment lines, without "comment " ("TextureFile obj_000001.png").
  std::vector<std::string> comments;
};

/// NOT_FOUND for a missing file; INVALID_ARGUMENT for a malformed or truncated one.
absl::StatusOr<PointTable> ReadPcd(const std::string& path);
absl::StatusOr<PlyData> ReadPly(const std::string& path);

/// Binary PCD v0.7 (VIEWPOINT from the table); INTERNAL when the file cannot be written.
absl::Status WritePcdBinary(const std::string& path, const PointTable& table);
/// Binary little-endian PLY: the comments, the table's fields as scalar properties of
/// `vertex`, then the faces as `property list uchar int vertex_indices`.
absl::Status WritePlyBinary(const std::string& path, const PlyData& ply);

}  // namespace scenepose
