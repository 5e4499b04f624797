#include "synth/decoys.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/mesh_builder.h"

namespace scenepose {
namespace {

constexpr Rgb8 kPaper{245, 245, 245};

/// The object's bounding box, object frame (its mesh, else its points).
Box3 ObjectBox(const SynthObject& o) {
  if (!o.mesh.vertices.empty()) return BoundingBox(o.mesh.vertices);
  return BoundingBox(o.points.empty() ? o.surface.points : o.points.points);
}

/// A direction above the object's equator, `seed`ed: azimuth anywhere, elevation 20-70 deg.
Eigen::Vector3d ViewDirection(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const double az = 2 * M_PI * uni(rng), el = (20.0 + 50.0 * uni(rng)) * M_PI / 180.0;
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

/// A window of `share` of each side of `image`, placed at random.
ColorImage Crop(const ColorImage& image, double share, std::mt19937_64& rng) {
  const int w = std::max(1, static_cast<int>(std::lround(share * image.width))),
            h = std::max(1, static_cast<int>(std::lround(share * image.height)));
  const int x0 = static_cast<int>(rng() % static_cast<uint64_t>(image.width - w + 1)),
            y0 = static_cast<int>(rng() % static_cast<uint64_t>(image.height - h + 1));
  ColorImage out(w, h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) out.at(u, v) = image.at(x0 + u, y0 + v);
  return out;
}

/// The size of a card that prints `image` at `metres_per_px`.
Eigen::Vector3f Card(const ColorImage& image, double metres_per_px, double thickness) {
  return Eigen::Vector3f(static_cast<float>(std::max(0.01, image.width * metres_per_px)),
                         static_cast<float>(std::max(0.01, image.height * metres_per_px)),
                         static_cast<float>(thickness));
}

}  // namespace

absl::Status DecoyOptions::Validate() const {
  if (picture_px < 16 || picture_px > 2048)
    return absl::InvalidArgumentError("decoys: picture_px must be in [16, 2048]");
  if (!(min_crop > 0 && min_crop <= max_crop && max_crop <= 1))
    return absl::InvalidArgumentError("decoys: need 0 < min_crop <= max_crop <= 1");
  if (!(min_scale > 0 && min_scale <= max_scale && max_scale <= 10))
    return absl::InvalidArgumentError("decoys: need 0 < min_scale <= max_scale <= 10");
  if (!(card_thickness_m > 0 && card_thickness_m < 0.1))
    return absl::InvalidArgumentError("decoys: card_thickness_m must be in (0, 0.1) m");
  return absl::OkStatus();
}

absl::StatusOr<Picture> PictureOf(const SynthObject& object,
                                  const Eigen::Vector3d& direction,
                                  int picture_px) {
  const Box3 box = ObjectBox(object);
  if (!(box.max.array() >= box.min.array()).all())
    return absl::InvalidArgumentError(
        absl::StrCat("picture of object ", object.id, ": no geometry"));
  if (!(direction.norm() > 0.5))
    return absl::InvalidArgumentError("picture: the direction must be a unit vector");
  const Eigen::Vector3d c = (0.5f * (box.min + box.max)).cast<double>();
  const double radius = std::max(0.5 * box.Extent().norm(), 1e-4);
  // The camera 1 m from the centre, its focal length making the bounding sphere picture_px
  // across.
  constexpr double kDistance = 1.0;
  Intrinsics k;
  k.width = k.height = picture_px + 8;
  k.fx = k.fy = picture_px * kDistance / (2 * radius);
  k.cx = k.cy = 0.5 * (k.width - 1);
  const Eigen::Vector3d d = direction.normalized();
  const Eigen::Vector3d up =
      std::abs(d.z()) > 0.95 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
  const Eigen::Isometry3d cam_to_obj = LookAt(c + kDistance * d, c, up);
  RenderObject r;
  if (!object.mesh.triangles.empty()) {
    r.mesh = &object.mesh;
  } else {
    r.points = object.points.empty() ? &object.surface : &object.points;
  }
  r.pose = cam_to_obj.inverse();
  // Unshaded: the print carries the object's own colours (as an evenly lit product photo
  // does), and the scene's light shades it as it shades the object.
  RenderOptions ro;
  ro.shade = false;
  SP_ASSIGN_OR_RETURN(const RenderResult rr, Render({r}, k, ro));
  PixelBox b;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      if (rr.instance.at(u, v) == 0) continue;
      b = b.empty() ? PixelBox{u, v, u, v}
                    : PixelBox{std::min(b.x_min, u), std::min(b.y_min, v), std::max(b.x_max, u),
                               std::max(b.y_max, v)};
    }
  if (b.empty())
    return absl::InternalError(
        absl::StrCat("picture of object ", object.id, ": nothing drawn from that direction"));
  Picture p;
  p.metres_per_px = kDistance / k.fx;
  p.distance_m = kDistance;
  p.image = ColorImage(b.x_max - b.x_min + 1, b.y_max - b.y_min + 1);
  for (int v = b.y_min; v <= b.y_max; ++v)
    for (int u = b.x_min; u <= b.x_max; ++u)
      p.image.at(u - b.x_min, v - b.y_min) = rr.instance.at(u, v) != 0 ? rr.color.at(u, v) : kPaper;
  return p;
}

absl::StatusOr<std::vector<ClutterMesh>> MakeDecoys(const std::vector<SynthObject>& objects,
                                                    const DecoyOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<ClutterMesh> out;
  auto add = [&out](Mesh mesh) -> absl::Status {
    SP_ASSIGN_OR_RETURN(ClutterMesh m, MakeClutterMesh(std::move(mesh)));
    out.push_back(std::move(m));
    return absl::OkStatus();
  };
  const size_t n = objects.size();
  for (size_t i = 0; i < n; ++i) {
    const SynthObject& self = objects[i];
    const Box3 box = ObjectBox(self);
    if (!(box.max.array() >= box.min.array()).all())
      return absl::InvalidArgumentError(
          absl::StrCat("decoys: object ", self.id, " has no geometry"));
    // A printed box: this object's extent, another object's picture (with one object, its own
    // picture on a box of its extent turned on its side: still not the object).
    const SynthObject& other = objects[(i + 1) % n];
    SP_ASSIGN_OR_RETURN(Picture print, PictureOf(other, ViewDirection(rng), o.picture_px));
    Eigen::Vector3f size = box.Extent().cwiseMax(0.01f);
    if (n == 1) size = Eigen::Vector3f(size.y(), size.z(), size.x());
    SP_RETURN_IF_ERROR(
        add(MakePrintedBox(size, Eigen::Isometry3f::Identity(),
                           std::make_shared<const ColorImage>(std::move(print.image)))));
    // A face card: a head-on picture of one of its sides, printed at its own scale on a
    // board: its SIFT features lie as they do on that side, so they fit the object's pose.
    const int axis = static_cast<int>(rng() % 3);
    const double sign = rng() % 2 == 0 ? 1.0 : -1.0;
    Eigen::Vector3d dir = Eigen::Vector3d::Zero();
    dir[axis] = sign;
    SP_ASSIGN_OR_RETURN(const Picture face, PictureOf(self, dir, o.picture_px));
    const double face_m_per_px =
        face.metres_per_px * (face.distance_m - 0.5 * box.Extent()[axis]) / face.distance_m;
    ColorImage face_crop = Crop(face.image, o.min_crop + (o.max_crop - o.min_crop) * uni(rng), rng);
    SP_RETURN_IF_ERROR(add(MakePrintedBox(
        Card(face_crop, face_m_per_px, o.card_thickness_m), Eigen::Isometry3f::Identity(),
        std::make_shared<const ColorImage>(std::move(face_crop)))));
    // A scaled card: a crop of a picture from above its equator, printed at another scale.
    SP_ASSIGN_OR_RETURN(Picture own, PictureOf(self, ViewDirection(rng), o.picture_px));
    ColorImage crop = Crop(own.image, o.min_crop + (o.max_crop - o.min_crop) * uni(rng), rng);
    double scale = o.min_scale + (o.max_scale - o.min_scale) * uni(rng);
    if (std::abs(scale - 1.0) < 0.1) scale = scale < 1.0 ? 0.9 : 1.1;
    // The print lies on the card's +z face as the picture was taken: u along x, v along y.
    SP_RETURN_IF_ERROR(add(MakePrintedBox(Card(crop, own.metres_per_px * scale, o.card_thickness_m),
                                          Eigen::Isometry3f::Identity(),
                                          std::make_shared<const ColorImage>(std::move(crop)))));
  }
  return out;
}

}  // namespace scenepose
