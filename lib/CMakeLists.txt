# libscenepose: the perception library. No gRPC and no protobuf here (proto/wire/pipeline_codec.cc and
# proto/wire/ are where the wire format meets these types).
# PCL's heavy headers are confined to a few .cc files of scenepose_lib (normals, supervoxels,
# pcl_obj_rec_ransac, cshot, fpfh, pcl_verification); public headers use Eigen, absl and
# plain structs. scenepose_base links no PCL: point files are read by io/point_files.
#
# Two targets, so that what a client needs does not drag in the pipelines:
# scenepose_base (core, io, geometry without PCL, render, eval) and scenepose_lib (the rest).
# The include arrows between the folders are checked by tests/layers/check_layers.py.
add_library(scenepose_base STATIC
  core/frame.cc
  core/geometry_types.cc
  core/guard.cc
  core/intrinsics.cc
  core/scratch_budget.cc
  io/bop_dataset.cc
  io/image_io.cc
  io/model_io.cc
  io/point_files.cc
  io/pcd_frame.cc
  geometry/depth_cloud.cc
  geometry/depth_normals.cc
  geometry/support_plane.cc
  geometry/support_workspace.cc
  geometry/surface_sampling.cc
  geometry/voxel_grid.cc
  render/rasterizer.cc
  render/virtual_scan.cc
  eval/model_points.cc
  eval/overlay.cc
  eval/pose_metric.cc
  eval/segmentation_score.cc
)
target_include_directories(scenepose_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(scenepose_base PRIVATE ${SCENEPOSE_WARNINGS})
target_link_libraries(scenepose_base
  PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings
  PRIVATE liblzf::liblzf ${OpenCV_LIBS} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json Threads::Threads)

add_library(scenepose_lib STATIC
  geometry/normals.cc
  synth/bop_writer.cc
  synth/clutter.cc
  synth/environments.cc
  synth/hand_tools.cc
  synth/household_objects.cc
  synth/mesh_builder.cc
  synth/procedural_objects.cc
  synth/scene_generator.cc
  synth/sensor_model.cc
  synth/sensor_stats.cc
  synth/textures.cc
  synth/training_views.cc
  registration/acceptance.cc
  registration/model_library.cc
  registration/obj_rec_ransac.cc
  registration/oriented_pair.cc
  registration/ppf_model.cc
  registration/ppf_recognizer.cc
  registration/recognizer.cc
  features/codebook.cc
  features/cshot.cc
  pooling/integral_pooling.cc
  pooling/lab_pooling.cc
  segmentation/linear_svm.cc
  segmentation/midlevel.cc
  segmentation/region_hierarchy.cc
  segmentation/hierarchical.cc
  features/fpfh.cc
  geometry/supervoxels.cc
  textured/sorsac.cc
  textured/textured.cc
  pipeline/preprocess.cc
  pipeline/pipeline.cc
  pipeline/pipeline_request.cc
  pipeline/stages.cc
  pipeline/driver.cc
  pipeline/fusion.cc
  pipeline/tracking.cc
  pipeline/bundle_loader.cc
  pipelines/orr/orr.cc
  pipelines/orr/rounds.cc
  pipelines/baseline/baseline.cc
  pipelines/midlevel/midlevel_pipeline.cc
  pipelines/textured/textured_pipeline.cc
  pipelines/hierarchical/hierarchical_pipeline.cc
  pipelines/hierarchical/nms.cc
  pipelines/registry.cc
  verification/verification_object.cc
  verification/hypothesis_evidence.cc
  verification/global_selection.cc
  verification/calibration.cc
  verification/pcl_verification.cc
  verification/verifier.cc
  verification/verification_mode.cc
  workflow/evaluator.cc
  workflow/fusion_eval.cc
  model/model_bundle.cc
  model/verification_settings.cc
  workflow/calibration_trainer.cc
  workflow/pose_scoring.cc
  workflow/trainer.cc
  registration/pcl_obj_rec_ransac.cc
)
target_include_directories(scenepose_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(scenepose_lib SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${LIBSVM_INCLUDE_DIR} ${LIBLINEAR_INCLUDE_DIR})
target_compile_definitions(scenepose_lib PRIVATE ${PCL_DEFINITIONS})
target_compile_options(scenepose_lib PRIVATE ${SCENEPOSE_WARNINGS})
target_link_libraries(scenepose_lib
  PUBLIC scenepose_base Eigen3::Eigen absl::status absl::statusor absl::strings
  # libsvm first: PCL's libpcl_ml carries its own copy of libsvm and exports the same C
  # symbols (svm_train, ...); linked after it, ours would silently run PCL's copy against
  # Debian's libsvm 3.24 header.
  PRIVATE ${LIBSVM_LIBRARY} ${LIBLINEAR_LIBRARY} ${PCL_LIBRARIES} ${OpenCV_LIBS} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
          Threads::Threads)
