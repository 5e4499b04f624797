// The ObjRecRANSAC model library: for every object, its oriented point pairs at the pair
// width hashed by descriptor (Papazov & Burschka, ACCV 2010, Sec. 3.1), plus the points the
// acceptance test projects into the camera. Immutable after Build and shared by all workers.
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "registration/oriented_pair.h"

namespace scenepose {

struct ModelLibraryOptions {
  /// Pair width d as a fraction of the object's diameter (ISRR'15 Sec. 2.1: 60 %).
  double pair_width_fraction = 0.6;
  /// Longest pair width, metres; 0 = no cap (ISRR'15). ICRA'16 uses pairs of 0.07 m for hand
  /// tools: in clutter a long pair's second point seldom lands on the same, partly hidden,
  /// elongated object. >= 0.
  double max_pair_width_m = 0.0;
  /// Pairs count when their length is within this of d, metres, > 0.
  double pair_width_tolerance_m = 0.004;
  /// Spacing of the points whose pairs are hashed, metres, > 0.
  double library_voxel_m = 0.005;
  /// Spacing of the points tested in the acceptance function, metres, > 0.
  double test_voxel_m = 0.004;
  /// Descriptor hash cell edge, radians, in (0, pi/2].
  double angle_bin_rad = 0.17453;  // 10 degrees
  PairLimits limits;

  /// The pair width of an object of diameter `diameter_m`, metres.
  double PairWidth(double diameter_m) const {
    const double d = pair_width_fraction * diameter_m;
    return max_pair_width_m > 0.0 ? std::min(d, max_pair_width_m) : d;
  }
  absl::Status Validate() const;
};

/// One object's input: its surface points with outward normals, in the object frame (metres).
struct ModelInput {
  int id = 0;
  std::string name;
  OrientedPoints surface;
  double diameter_m = 0.0;  ///< 0 = compute from the points
  /// Poses that put the surface in the same place are equivalent (the bundle's flag).
  bool symmetric = false;
};

struct ModelPair {
  PairDescriptor desc;
  PairFrame frame;
};

class ModelLibrary {
 public:
  struct Object {
    int id = 0;
    std::string name;
    double diameter_m = 0.0;
    double pair_width_m = 0.0;
    OrientedPoints library_points;
    /// Acceptance-test points in a fixed shuffled order: any prefix is spread over the model.
    OrientedPoints test_points;
    Vec3f centroid = Vec3f::Zero();    ///< of the test points, object frame
    bool symmetric = false;            ///< ModelInput::symmetric
    std::vector<uint32_t> cell_begin;  ///< CSR offsets into pairs, one per hash cell + 1
    std::vector<ModelPair> pairs;      ///< ordered pairs (both orders), grouped by cell
  };

  static absl::StatusOr<std::shared_ptr<const ModelLibrary>> Build(
      const std::vector<ModelInput>& models, const ModelLibraryOptions& options);

  const std::vector<Object>& objects() const { return objects_; }
  /// nullptr for an unknown id.
  const Object* Find(int id) const;
  const ModelLibraryOptions& options() const { return options_; }

  /// Appends to `out` the pairs of `object` whose descriptor is within `tolerance_rad` of
  /// `desc` in every angle.
  void Candidates(const Object& object,
                  const PairDescriptor& desc,
                  float tolerance_rad,
                  std::vector<const ModelPair*>* out) const;
  int CellIndex(const PairDescriptor& d) const;

 private:
  ModelLibraryOptions options_;
  int bins_ = 0;
  std::vector<Object> objects_;
};

}  // namespace scenepose
