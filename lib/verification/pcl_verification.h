// PCL 1.13's hypothesis verifiers behind plain types, as a comparison to ours on the same
// candidates: pcl::GlobalHypothesesVerification (Aldoma et al., ECCV 2012) and pcl::PapazovHV
// (Papazov & Burschka's conflict graph). PCL headers stay in the .cc.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "verification/verification_object.h"

namespace scenepose {

struct PclVerifierOptions;

struct PclCandidate {
  const VerificationObject* object = nullptr;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

/// Which candidates PCL's verifier keeps. `papazov` false: GO. `explainable` (optional)
/// restricts the scene cloud to the pixels objects may explain. The visible part of each
/// candidate is computed here (PCL 1.13's occlusion reasoning reads uninitialised memory, see
/// the .cc). Note that PCL 1.13's GO keeps, of each model, only the points whose normal is
/// NOT finite (hv_go.hpp addModel inverts its NaN check), so it explains nothing and keeps
/// nothing (tests/verification/verification_test.cc shows it).
absl::StatusOr<std::vector<bool>> PclVerify(const Frame& frame,
                                            const std::vector<uint8_t>& explainable,
                                            const std::vector<PclCandidate>& candidates,
                                            bool papazov,
                                            const PclVerifierOptions& options);

}  // namespace scenepose
