#include "eval/overlay.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/status_macros.h"
#include "render/rasterizer.h"

namespace scenepose {
namespace {

cv::Scalar ObjectColour(int id) {  // distinct hues per object id (BGR)
  const double h = std::fmod(id * 0.618033988749895, 1.0) * 180.0;
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(h, 200, 255)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return cv::Scalar(c[0], c[1], c[2]);
}

cv::Scalar KindColour(const OverlayItem& it) {
  switch (it.kind) {
    case OverlayItem::Kind::kCorrect:
      return cv::Scalar(60, 220, 60);
    case OverlayItem::Kind::kWrong:
      return cv::Scalar(40, 40, 230);
    case OverlayItem::Kind::kMissed:
      return cv::Scalar(0, 230, 255);
    default:
      return ObjectColour(it.object_id);
  }
}

cv::Mat Base(const Frame& f) {
  cv::Mat img(f.intrinsics.height, f.intrinsics.width, CV_8UC3);
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) {
      if (!f.color.empty()) {
        const Rgb8 c = f.color.at(u, v);
        img.at<cv::Vec3b>(v, u) = cv::Vec3b(c.b, c.g, c.r);
      } else {
        const float z = f.depth.at(u, v);
        const uint8_t g =
            z > 0 ? static_cast<uint8_t>(std::clamp(255.0f - 100.0f * z, 30.0f, 255.0f)) : 0;
        img.at<cv::Vec3b>(v, u) = cv::Vec3b(g, g, g);
      }
    }
  }
  return img;
}

void DashedContours(cv::Mat& img,
                    const std::vector<std::vector<cv::Point>>& contours,
                    const cv::Scalar& c) {
  for (const auto& ct : contours)
    for (size_t i = 0; i + 1 < ct.size(); ++i)
      if ((i / 6) % 2 == 0) cv::line(img, ct[i], ct[i + 1], c, 2, cv::LINE_AA);
}

void Axes(cv::Mat& img, const Intrinsics& k, const Eigen::Isometry3d& T, double len) {
  const Eigen::Vector3d o = T.translation();
  if (o.z() <= 0.05) return;
  const Eigen::Vector2d po = k.Project(o);
  const cv::Scalar colours[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 200, 0),
                                 cv::Scalar(255, 80, 0)};
  for (int a = 0; a < 3; ++a) {
    const Eigen::Vector3d e = o + len * T.linear().col(a);
    if (e.z() <= 0.05) continue;
    const Eigen::Vector2d pe = k.Project(e);
    cv::line(img, cv::Point2d(po.x(), po.y()), cv::Point2d(pe.x(), pe.y()), colours[a], 2,
             cv::LINE_AA);
  }
}

}  // namespace

absl::StatusOr<ColorImage> DrawOverlay(const Frame& frame,
                                       const std::vector<OverlayItem>& items,
                                       const std::map<int, EvalModel>& models,
                                       const LabelImage* labels) {
  SP_RETURN_IF_ERROR(frame.intrinsics.Validate());
  const Intrinsics& k = frame.intrinsics;
  cv::Mat img = Base(frame);
  const cv::Mat plain = img.clone();
  for (const OverlayItem& it : items) {
    auto m = models.find(it.object_id);
    const cv::Scalar colour = KindColour(it);
    cv::Point text_at(static_cast<int>(k.Project(it.pose.translation()).x()),
                      static_cast<int>(k.Project(it.pose.translation()).y()));
    if (m != models.end()) {
      RenderObject r;
      OrientedPoints pts;
      if (!m->second.mesh.triangles.empty()) {
        r.mesh = &m->second.mesh;
      } else {
        pts.points = m->second.points;
        r.points = &pts;
      }
      r.pose = it.pose;
      SP_ASSIGN_OR_RETURN(RenderResult rr, Render({r}, k));
      cv::Mat mask(k.height, k.width, CV_8UC1, cv::Scalar(0));
      for (int v = 0; v < k.height; ++v)
        for (int u = 0; u < k.width; ++u) mask.at<uint8_t>(v, u) = rr.instance.at(u, v) ? 255 : 0;
      std::vector<std::vector<cv::Point>> contours;
      cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
      if (it.kind == OverlayItem::Kind::kMissed) {
        DashedContours(img, contours, colour);
      } else {
        cv::Mat tinted = img.clone();
        tinted.setTo(colour, mask);
        cv::addWeighted(img, 0.55, tinted, 0.45, 0.0, tinted);
        tinted.copyTo(img, mask);
        cv::drawContours(img, contours, -1, colour, 2, cv::LINE_AA);
        Axes(img, k, it.pose, 0.4 * m->second.diameter_m);
      }
      const cv::Rect box =
          contours.empty() ? cv::Rect(text_at, cv::Size(1, 1)) : cv::boundingRect(contours[0]);
      text_at = cv::Point(box.x, std::max(12, box.y - 4));
    } else {
      Axes(img, k, it.pose, 0.05);
    }
    if (!it.text.empty()) {
      cv::putText(img, it.text, text_at, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 3,
                  cv::LINE_AA);
      cv::putText(img, it.text, text_at, cv::FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv::LINE_AA);
    }
  }
  if (labels != nullptr && labels->width == k.width && labels->height == k.height) {
    cv::Mat right = plain.clone();
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const int l = labels->at(u, v);
        if (l == 0) continue;
        const cv::Scalar c = ObjectColour(l);
        cv::Vec3b& p = right.at<cv::Vec3b>(v, u);
        for (int ch = 0; ch < 3; ++ch) p[ch] = static_cast<uint8_t>(0.4 * p[ch] + 0.6 * c[ch]);
      }
    cv::hconcat(img, right, img);
  }
  ColorImage out(img.cols, img.rows);
  for (int v = 0; v < img.rows; ++v)
    for (int u = 0; u < img.cols; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      out.at(u, v) = Rgb8{p[2], p[1], p[0]};
    }
  return out;
}

}  // namespace scenepose
