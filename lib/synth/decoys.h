// Decoys: things that look like a bundle's objects but are none of them, the hard negatives a
// score calibration must see before it can tell a right answer from a wrong one when the
// pipeline recognises objects by their appearance (textured, ICARCV'14). Three kinds per object:
//   - a printed box: a box of the object's extent whose every face carries a picture of
//     another object of the set (a box printed with another product's artwork);
//   - a face card: a board printed with a head-on picture of one of the object's sides at its
//     own scale (a catalogue page, a box lid): its features lie as they do on that side, so
//     they fit the object's pose, though the object is not there;
//   - a scaled card: a board printed with a crop of a picture of the object from above, at a
//     scale other than its own (a poster, a photo).
// A scene places them as unknown clutter (SceneGeneratorOptions::decoys): a detection on one is
// wrong.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "core/image.h"
#include "synth/scene_generator.h"

namespace scenepose {

struct DecoyOptions {
  /// The pictures: the object rendered alone by an ideal camera, this many pixels across its
  /// larger side (the print's resolution), from a direction above its equator.
  int picture_px = 512;
  /// The cards' crops of their pictures: a window of this share of each side, in (0, 1].
  double min_crop = 0.6, max_crop = 1.0;
  /// The scaled card's print scale against the object's own size; scales within 10 % of 1
  /// are pushed out of that band (the face card is the one at the object's scale).
  double min_scale = 0.6, max_scale = 1.5;
  /// Thick enough to stand above the support plane's mask (textured keeps points 5 mm above
  /// it, ICARCV'14 Eq. 1): a paper-thin print would be masked out with the table.
  double card_thickness_m = 0.01;
  uint64_t seed = 1;

  absl::Status Validate() const;
};

/// The object as an ideal camera sees it from `direction` (object frame, unit, pointing from
/// the object to the camera), unshaded, cropped to its silhouette on white paper;
/// `metres_per_px` is the picture's scale at the object's centre.
struct Picture {
  ColorImage image;
  double metres_per_px = 0.0;
  double distance_m = 0.0;  ///< of the camera from the object's bounding-box centre
};
absl::StatusOr<Picture> PictureOf(const SynthObject& object,
                                  const Eigen::Vector3d& direction,
                                  int picture_px);

/// A printed box, a face card and a scaled card for each of `objects` (in their order, in
/// that order), each centred on its bounding box, with its clutter scan for the scenes that
/// place it. Deterministic for options.seed.
absl::StatusOr<std::vector<ClutterMesh>> MakeDecoys(const std::vector<SynthObject>& objects,
                                                    const DecoyOptions& options);

}  // namespace scenepose
