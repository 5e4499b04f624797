#include "wire/frame_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "io/image_io.h"

namespace scenepose {
namespace {

// Wire bounds beyond which no sensor goes (and float coordinates would overflow).
constexpr double kMinFocalPx = 1.0, kMaxFocalPx = 1e5;
constexpr double kMaxMetresPerUnit = 0.01;  // 1 cm units: 655 m of range
constexpr double kMaxDepthToColorM = 10.0;

absl::StatusOr<Intrinsics> IntrinsicsFromProto(const pb::CameraIntrinsics& k,
                                               const char* what,
                                               uint64_t max_pixels) {
  Intrinsics out;
  out.fx = k.fx();
  out.fy = k.fy();
  out.cx = k.cx();
  out.cy = k.cy();
  out.width = static_cast<int>(std::min<uint32_t>(k.width(), 1u << 30));
  out.height = static_cast<int>(std::min<uint32_t>(k.height(), 1u << 30));
  if (auto s = out.Validate(); !s.ok())
    return absl::InvalidArgumentError(absl::StrCat(what, " ", s.message()));
  // Bounds a camera can have, so that no back-projected coordinate is out of float range.
  for (auto [name, v] : {std::pair<const char*, double>{"fx", out.fx}, {"fy", out.fy}}) {
    if (v < kMinFocalPx || v > kMaxFocalPx) {
      return absl::InvalidArgumentError(absl::StrCat(
          what, " ", name, " = ", v, " pixels; expected ", kMinFocalPx, " to ", kMaxFocalPx));
    }
  }
  for (auto [name, v, side] : {std::tuple<const char*, double, int>{"cx", out.cx, out.width},
                               {"cy", out.cy, out.height}}) {
    if (v < -side || v > 2.0 * side) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " ", name, " = ", v, " pixels; expected within -", side, " to ",
                       2 * side, " (the image's size either side of it)"));
    }
  }
  const uint64_t pixels = static_cast<uint64_t>(out.width) * static_cast<uint64_t>(out.height);
  if (max_pixels != 0 && pixels > max_pixels) {
    return absl::InvalidArgumentError(absl::StrCat(what, " ", out.width, " x ", out.height, " = ",
                                                   pixels, " pixels; this server takes at most ",
                                                   max_pixels, " pixels per image (--max-pixels)"));
  }
  return out;
}

absl::StatusOr<DepthImage> DepthFromProto(const pb::DepthImage& d, const Intrinsics& k) {
  const double scale = d.metres_per_unit();
  if (!std::isfinite(scale) || scale <= 0.0 || scale > kMaxMetresPerUnit) {
    return absl::InvalidArgumentError(absl::StrCat("depth.metres_per_unit = ", scale,
                                                   "; expected > 0 and at most ", kMaxMetresPerUnit,
                                                   " (0.001 for millimetres)"));
  }
  if (d.data().empty())
    return absl::InvalidArgumentError("depth.data is empty; a frame needs depth");
  DepthImage out;
  switch (d.encoding()) {
    case pb::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE: {
      const size_t expected = static_cast<size_t>(k.width) * k.height * 2;
      if (d.data().size() != expected) {
        return absl::InvalidArgumentError(
            absl::StrCat("depth.data holds ", d.data().size(),
                         " bytes; expected width * height * 2 = ", expected));
      }
      out = DepthImage(k.width, k.height);
      const auto* bytes = reinterpret_cast<const uint8_t*>(d.data().data());
      for (size_t i = 0; i < out.size(); ++i) {
        const uint16_t v = static_cast<uint16_t>(bytes[2 * i] | (bytes[2 * i + 1] << 8));
        out.data[i] = static_cast<float>(v * scale);
      }
      break;
    }
    case pb::DepthImage::DEPTH_ENCODING_PNG16: {
      // The header's size must match before anything is decoded (no buffer for a bomb).
      auto size = EncodedImageSize(d.data());
      if (size.ok() && (size->first != k.width || size->second != k.height)) {
        return absl::InvalidArgumentError(absl::StrCat("depth PNG header says ", size->first, " x ",
                                                       size->second, "; intrinsics say ", k.width,
                                                       " x ", k.height));
      }
      SP_ASSIGN_OR_RETURN(out, DecodeDepthPng(d.data(), scale));
      if (out.width != k.width || out.height != k.height) {
        return absl::InvalidArgumentError(absl::StrCat("depth PNG is ", out.width, " x ",
                                                       out.height, "; intrinsics say ", k.width,
                                                       " x ", k.height));
      }
      break;
    }
    default:
      return absl::InvalidArgumentError(
          "depth.encoding is unspecified; expected RAW_UINT16_LE or PNG16");
  }
  return out;
}

absl::StatusOr<ColorImage> ColorPixels(const pb::ColorImage& c, int w, int h) {
  switch (c.encoding()) {
    case pb::ColorImage::COLOR_ENCODING_RAW_RGB8: {
      const size_t expected = static_cast<size_t>(w) * h * 3;
      if (c.data().size() != expected) {
        return absl::InvalidArgumentError(
            absl::StrCat("color.data holds ", c.data().size(),
                         " bytes; expected width * height * 3 = ", expected));
      }
      ColorImage out(w, h);
      std::memcpy(out.data.data(), c.data().data(), expected);
      return out;
    }
    case pb::ColorImage::COLOR_ENCODING_PNG:
    case pb::ColorImage::COLOR_ENCODING_JPEG: {
      auto size = EncodedImageSize(c.data());
      if (size.ok() && (size->first != w || size->second != h)) {
        return absl::InvalidArgumentError(absl::StrCat("colour image header says ", size->first,
                                                       " x ", size->second, "; expected ", w, " x ",
                                                       h));
      }
      SP_ASSIGN_OR_RETURN(ColorImage out, DecodeColorImage(c.data()));
      if (out.width != w || out.height != h) {
        return absl::InvalidArgumentError(absl::StrCat("colour image is ", out.width, " x ",
                                                       out.height, "; expected ", w, " x ", h));
      }
      return out;
    }
    default:
      return absl::InvalidArgumentError(
          "color.encoding is unspecified; expected RAW_RGB8, PNG or JPEG");
  }
}

/// Nearest-pixel registration of a colour image from another camera onto the depth pixels.
ColorImage Register(const ColorImage& color,
                    const Intrinsics& ck,
                    const Eigen::Isometry3d& d2c,
                    const DepthImage& depth,
                    const Intrinsics& dk) {
  ColorImage out(dk.width, dk.height);
  for (int v = 0; v < dk.height; ++v) {
    for (int u = 0; u < dk.width; ++u) {
      const float z = depth.at(u, v);
      if (!(z > 0)) continue;
      const Eigen::Vector3d p = d2c * dk.BackProject(u, v, z);
      if (p.z() <= 0) continue;
      const Eigen::Vector2d uv = ck.Project(p);
      const int cu = static_cast<int>(std::lround(uv.x())),
                cv = static_cast<int>(std::lround(uv.y()));
      if (color.Contains(cu, cv)) out.at(u, v) = color.at(cu, cv);
    }
  }
  return out;
}

}  // namespace

absl::StatusOr<Eigen::Isometry3d> TransformFromProto(const pb::RigidTransform& t,
                                                     const std::string& what,
                                                     double max_translation_m) {
  if (t.rotation_size() != 9) {
    return absl::InvalidArgumentError(absl::StrCat(what, " rotation has ", t.rotation_size(),
                                                   " values; expected 9 (row-major 3x3)"));
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 9; ++i) T.linear()(i / 3, i % 3) = t.rotation(i);
  T.translation() =
      Eigen::Vector3d(t.translation_m().x(), t.translation_m().y(), t.translation_m().z());
  if (T.translation().norm() > max_translation_m) {
    return absl::InvalidArgumentError(absl::StrCat(what, " translation is ", T.translation().norm(),
                                                   " m; expected at most ", max_translation_m,
                                                   " m"));
  }
  SP_RETURN_IF_ERROR(ValidateRigid(T, what));  // finite, orthonormal within 1e-4, det +1
  return T;
}

absl::StatusOr<Frame> FrameFromProto(const pb::Frame& in, uint64_t max_pixels) {
  if (!in.has_depth_intrinsics())
    return absl::InvalidArgumentError("frame.depth_intrinsics is missing");
  if (!in.has_depth())
    return absl::InvalidArgumentError("frame.depth is missing; a frame needs depth");
  Frame f;
  f.frame_id = in.frame_id();
  f.timestamp_s = in.timestamp().seconds() + in.timestamp().nanos() * 1e-9;
  SP_ASSIGN_OR_RETURN(f.intrinsics,
                      IntrinsicsFromProto(in.depth_intrinsics(), "depth_intrinsics:", max_pixels));
  SP_ASSIGN_OR_RETURN(f.depth, DepthFromProto(in.depth(), f.intrinsics));
  if (in.has_color() && !in.color().data().empty()) {
    const pb::ColorImage& c = in.color();
    Intrinsics ck = f.intrinsics;
    if (c.has_intrinsics()) {
      SP_ASSIGN_OR_RETURN(ck, IntrinsicsFromProto(c.intrinsics(), "color.intrinsics:", max_pixels));
    }
    SP_ASSIGN_OR_RETURN(ColorImage pixels, ColorPixels(c, ck.width, ck.height));
    if (c.has_intrinsics() || c.has_depth_to_color()) {
      Eigen::Isometry3d d2c = Eigen::Isometry3d::Identity();
      if (c.has_depth_to_color()) {
        SP_ASSIGN_OR_RETURN(
            d2c, TransformFromProto(c.depth_to_color(), "depth_to_color", kMaxDepthToColorM));
      }
      f.color = Register(pixels, ck, d2c, f.depth, f.intrinsics);
    } else {
      f.color = std::move(pixels);
    }
  }
  if (in.has_camera_to_world()) {
    SP_ASSIGN_OR_RETURN(f.camera_to_world,
                        TransformFromProto(in.camera_to_world(), "camera_to_world", 1e4));
  }
  SP_RETURN_IF_ERROR(f.Validate());
  if (f.ValidDepthCount() == 0)
    return absl::InvalidArgumentError("depth has no valid (non-zero) pixel");
  return f;
}

absl::Status FrameToProto(const Frame& f, const FrameEncoding& enc, pb::Frame* out) {
  SP_RETURN_IF_ERROR(f.Validate());
  out->set_frame_id(f.frame_id);
  const double secs = std::floor(f.timestamp_s);
  out->mutable_timestamp()->set_seconds(static_cast<int64_t>(secs));
  out->mutable_timestamp()->set_nanos(static_cast<int32_t>((f.timestamp_s - secs) * 1e9));
  pb::CameraIntrinsics* k = out->mutable_depth_intrinsics();
  k->set_fx(f.intrinsics.fx);
  k->set_fy(f.intrinsics.fy);
  k->set_cx(f.intrinsics.cx);
  k->set_cy(f.intrinsics.cy);
  k->set_width(f.intrinsics.width);
  k->set_height(f.intrinsics.height);
  pb::DepthImage* d = out->mutable_depth();
  d->set_metres_per_unit(0.001);
  if (enc.depth_png) {
    d->set_encoding(pb::DepthImage::DEPTH_ENCODING_PNG16);
    SP_ASSIGN_OR_RETURN(*d->mutable_data(), EncodeDepthPng(f.depth, 0.001));
  } else {
    d->set_encoding(pb::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE);
    std::string bytes(f.depth.size() * 2, '\0');
    for (size_t i = 0; i < f.depth.size(); ++i) {
      const double mm = std::round(f.depth.data[i] * 1000.0);
      const uint16_t v = mm > 0 && mm <= 65535 ? static_cast<uint16_t>(mm) : 0;
      bytes[2 * i] = static_cast<char>(v & 0xff);
      bytes[2 * i + 1] = static_cast<char>(v >> 8);
    }
    d->set_data(std::move(bytes));
  }
  if (f.camera_to_world.has_value())
    TransformToProto(*f.camera_to_world, out->mutable_camera_to_world());
  if (!f.color.empty() && enc.color != "none") {
    pb::ColorImage* c = out->mutable_color();
    if (enc.color == "raw") {
      c->set_encoding(pb::ColorImage::COLOR_ENCODING_RAW_RGB8);
      c->set_data(reinterpret_cast<const char*>(f.color.data.data()), f.color.size() * 3);
    } else {
      const bool jpeg = enc.color == "jpeg";
      c->set_encoding(jpeg ? pb::ColorImage::COLOR_ENCODING_JPEG
                           : pb::ColorImage::COLOR_ENCODING_PNG);
      SP_ASSIGN_OR_RETURN(*c->mutable_data(),
                          EncodeColorImage(f.color, jpeg ? enc.jpeg_quality : 0));
    }
  }
  return absl::OkStatus();
}

Detection DetectionFromProto(const pb::Detection& p) {
  Detection d;
  d.object_id = p.object_id();
  d.object_name = p.object_name();
  d.score = p.score();
  d.raw_score = p.raw_score();
  if (p.rotation_size() == 9) {
    for (int i = 0; i < 9; ++i) d.pose.linear()(i / 3, i % 3) = p.rotation(i);
  }
  d.pose.translation() =
      Eigen::Vector3d(p.translation_m().x(), p.translation_m().y(), p.translation_m().z());
  d.fit_error_m = p.fit_error_m();
  d.visible_fraction = p.visible_fraction();
  d.inliers = p.inliers();
  d.inlier_fraction = p.inlier_fraction();
  d.box = {p.box().x_min(), p.box().y_min(), p.box().x_max(), p.box().y_max()};
  d.track_id = p.track_id();
  if (p.has_pose_in_world()) {
    auto w = TransformFromProto(p.pose_in_world(), "pose_in_world", 1e4);
    if (w.ok()) d.pose_in_world = *w;
  }
  return d;
}

void TransformToProto(const Eigen::Isometry3d& T, pb::RigidTransform* out) {
  out->clear_rotation();
  for (int i = 0; i < 9; ++i) out->add_rotation(T.linear()(i / 3, i % 3));
  out->mutable_translation_m()->set_x(T.translation().x());
  out->mutable_translation_m()->set_y(T.translation().y());
  out->mutable_translation_m()->set_z(T.translation().z());
}

LabelImage LabelsFromProto(const pb::LabelImage& l) {
  LabelImage out;
  const size_t n = static_cast<size_t>(l.width()) * l.height();
  if (n == 0 || l.labels_uint16_le().size() != 2 * n) return out;
  out = LabelImage(static_cast<int>(l.width()), static_cast<int>(l.height()), 0);
  const auto* b = reinterpret_cast<const uint8_t*>(l.labels_uint16_le().data());
  for (size_t i = 0; i < n; ++i) out.data[i] = b[2 * i] | (b[2 * i + 1] << 8);
  return out;
}

}  // namespace scenepose
