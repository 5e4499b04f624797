// Closed primitive meshes (boxes, cylinders) with per-vertex colours, the parts of the
// project's procedural objects and scene props.
#pragma once

#include <Eigen/Geometry>
#include <memory>

#include "core/geometry_types.h"

namespace scenepose {

/// A box of size `size` (metres) centred at `pose`'s origin, faces counter-clockwise outward.
Mesh MakeBox(const Eigen::Vector3f& size, const Eigen::Isometry3f& pose, Rgb8 color);
/// The same box with `print` on every face, upright and unmirrored seen from outside (u along
/// the face's first tangent axis, v along its second); vertex colours baked from it.
Mesh MakePrintedBox(const Eigen::Vector3f& size,
                    const Eigen::Isometry3f& pose,
                    std::shared_ptr<const ColorImage> print);
/// A capped cylinder along `pose`'s z axis, centred at its origin.
Mesh MakeCylinder(
    float radius, float length, const Eigen::Isometry3f& pose, Rgb8 color, int segments = 24);
/// A UV sphere centred at `pose`'s origin.
Mesh MakeSphere(float radius, const Eigen::Isometry3f& pose, Rgb8 color, int segments = 16);

/// Translation-only pose helper.
inline Eigen::Isometry3f At(float x, float y, float z) {
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.translation() = Eigen::Vector3f(x, y, z);
  return T;
}
/// Pose whose z axis points along `axis` (unit), placed at `origin`.
Eigen::Isometry3f Along(const Eigen::Vector3f& axis, const Eigen::Vector3f& origin);

}  // namespace scenepose
