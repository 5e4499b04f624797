# libscenepose: the perception library. No gRPC and no protobuf here (proto/wire/ is where the
# wire format meets these types).
#
# Each folder of lib/ is a module of its own, and so is each pipeline folder of lib/pipelines/:
# an object library (scenepose_mod_NAME) that declares the modules it builds on
# (scenepose_module(... DEPS ...)), the arrows of docs/architecture.md. The linker checks those
# arrows: link_check_NAME links the module's object files with those of the modules it declares
# (and theirs) and nothing else, so a call from a module into one it does not declare (an arrow
# that runs back up) is an undefined reference and fails the build. tests/layers/check_layers.py
# checks the same arrows on the #include lines.
#
# What the rest of the build links stays two archives, so that what a client needs does not
# drag in the pipelines: scenepose_base (core, io, geometry without PCL, render, eval) and
# scenepose_lib (every module). PCL's heavy headers are confined to the few .cc files of the
# *_pcl modules (normals, supervoxels, pcl_obj_rec_ransac, cshot, fpfh, pcl_verification);
# public headers use Eigen, absl and plain structs.

# scenepose_module(NAME [PCL] SOURCES file... DEPS module... [PRIVATE lib...])
function(scenepose_module name)
  cmake_parse_arguments(M "PCL" "" "SOURCES;DEPS;PRIVATE" ${ARGN})
  set(t scenepose_mod_${name})
  add_library(${t} OBJECT ${M_SOURCES})
  target_include_directories(${t} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${t} PRIVATE ${SCENEPOSE_WARNINGS})
  set(deps)
  foreach(d ${M_DEPS})
    list(APPEND deps scenepose_mod_${d})
  endforeach()
  target_link_libraries(${t} PUBLIC ${deps} Eigen3::Eigen absl::status absl::statusor absl::strings
                        PRIVATE nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX Threads::Threads
                                ${OpenCV_LIBS} ${M_PRIVATE})
  if(M_PCL)
    target_include_directories(${t} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
    target_compile_definitions(${t} PRIVATE ${PCL_DEFINITIONS})
  endif()
  set_property(GLOBAL PROPERTY scenepose_deps_${name} ${M_DEPS})
  set_property(GLOBAL APPEND PROPERTY scenepose_modules ${name})
endfunction()

# The modules `name` builds on, itself first, then every one it reaches.
function(scenepose_closure name out)
  set(seen ${name})
  set(todo ${name})
  while(todo)
    list(POP_FRONT todo m)
    get_property(ds GLOBAL PROPERTY scenepose_deps_${m})
    foreach(d ${ds})
      if(NOT d IN_LIST seen)
        list(APPEND seen ${d})
        list(APPEND todo ${d})
      endif()
    endforeach()
  endwhile()
  set(${out} ${seen} PARENT_SCOPE)
endfunction()

scenepose_module(core SOURCES core/frame.cc core/geometry_types.cc core/guard.cc
                 core/intrinsics.cc core/scratch_budget.cc)
scenepose_module(geometry DEPS core
                 SOURCES geometry/depth_cloud.cc geometry/depth_normals.cc
                         geometry/support_plane.cc geometry/support_workspace.cc
                         geometry/surface_sampling.cc geometry/voxel_grid.cc)
scenepose_module(geometry_pcl PCL DEPS geometry core
                 SOURCES geometry/normals.cc geometry/supervoxels.cc)
scenepose_module(render DEPS core SOURCES render/rasterizer.cc render/virtual_scan.cc)
scenepose_module(io DEPS geometry core PRIVATE liblzf::liblzf assimp::assimp
                 SOURCES io/bop_dataset.cc io/image_io.cc io/model_io.cc io/point_files.cc
                         io/pcd_frame.cc io/mesh_import.cc)
scenepose_module(eval DEPS io render geometry core
                 SOURCES eval/model_points.cc eval/overlay.cc eval/pose_metric.cc
                         eval/segmentation_score.cc)
scenepose_module(features PCL DEPS geometry_pcl geometry core
                 SOURCES features/codebook.cc features/cshot.cc features/fpfh.cc)
scenepose_module(pooling DEPS features geometry core
                 SOURCES pooling/integral_pooling.cc pooling/lab_pooling.cc)
scenepose_module(registration DEPS geometry core
                 SOURCES registration/acceptance.cc registration/model_library.cc
                         registration/obj_rec_ransac.cc registration/oriented_pair.cc
                         registration/ppf_model.cc registration/ppf_recognizer.cc
                         registration/recognizer.cc)
scenepose_module(registration_pcl PCL DEPS registration geometry core
                 SOURCES registration/pcl_obj_rec_ransac.cc)
scenepose_module(segmentation PCL DEPS pooling features geometry_pcl geometry core
                 SOURCES segmentation/linear_svm.cc segmentation/midlevel.cc
                         segmentation/region_hierarchy.cc segmentation/hierarchical.cc)
target_include_directories(scenepose_mod_segmentation SYSTEM PRIVATE ${LIBSVM_INCLUDE_DIR}
                           ${LIBLINEAR_INCLUDE_DIR})
scenepose_module(textured DEPS io geometry core
                 SOURCES textured/sorsac.cc textured/textured.cc)
scenepose_module(verification PCL DEPS render geometry core
                 SOURCES verification/verification_object.cc verification/hypothesis_evidence.cc
                         verification/global_selection.cc verification/calibration.cc
                         verification/pcl_verification.cc verification/verifier.cc
                         verification/verification_mode.cc)
scenepose_module(synth DEPS io render geometry core
                 SOURCES synth/bop_writer.cc synth/clutter.cc synth/decoys.cc synth/environments.cc
                         synth/hand_tools.cc synth/household_objects.cc synth/mesh_builder.cc
                         synth/procedural_objects.cc synth/scene_generator.cc
                         synth/sensor_model.cc synth/sensor_stats.cc synth/textures.cc
                         synth/training_views.cc)
scenepose_module(model DEPS verification io render geometry core
                 SOURCES model/model_bundle.cc model/verification_settings.cc)
scenepose_module(pipeline DEPS model verification registration geometry_pcl geometry render core
                 SOURCES pipeline/preprocess.cc pipeline/pipeline.cc pipeline/pipeline_request.cc
                         pipeline/stages.cc pipeline/driver.cc pipeline/fusion.cc
                         pipeline/tracking.cc)
# The pipelines, one module each; orr is what the ObjRecRANSAC ones share.
scenepose_module(pipelines_orr DEPS pipeline model registration registration_pcl
                 SOURCES pipelines/orr/orr.cc pipelines/orr/rounds.cc)
scenepose_module(pipelines_baseline DEPS pipelines_orr pipeline
                 SOURCES pipelines/baseline/baseline.cc)
scenepose_module(pipelines_midlevel DEPS pipelines_orr pipeline segmentation io
                 SOURCES pipelines/midlevel/midlevel_pipeline.cc)
scenepose_module(pipelines_hierarchical DEPS pipelines_orr pipeline segmentation io
                 SOURCES pipelines/hierarchical/hierarchical_pipeline.cc
                         pipelines/hierarchical/nms.cc)
scenepose_module(pipelines_textured DEPS pipeline textured io
                 SOURCES pipelines/textured/textured_pipeline.cc)
# The registry: the table of this build's pipelines, and loading a bundle with them.
scenepose_module(pipelines DEPS pipelines_baseline pipelines_midlevel pipelines_textured
                                pipelines_hierarchical pipeline model
                 SOURCES pipelines/registry.cc pipelines/bundle_loader.cc)
scenepose_module(workflow DEPS pipelines pipeline eval synth model io
                 SOURCES workflow/evaluator.cc workflow/fusion_eval.cc
                         workflow/calibration_trainer.cc workflow/pose_scoring.cc
                         workflow/trainer.cc workflow/train_flags.cc)

# The linker's check of the arrows, one executable per module (built with everything, never
# run): the module's objects and those of the modules it reaches, with the outside libraries.
get_property(modules GLOBAL PROPERTY scenepose_modules)
foreach(m ${modules})
  scenepose_closure(${m} reach)
  set(objects)
  foreach(r ${reach})
    list(APPEND objects $<TARGET_OBJECTS:scenepose_mod_${r}>)
  endforeach()
  add_executable(link_check_${m} ${CMAKE_SOURCE_DIR}/tests/layers/link_check.cc ${objects})
  target_link_libraries(link_check_${m} PRIVATE ${LIBSVM_LIBRARY} ${LIBLINEAR_LIBRARY}
                        ${PCL_LIBRARIES} ${OpenCV_LIBS} liblzf::liblzf assimp::assimp absl::status absl::statusor
                        absl::strings OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
                        Threads::Threads)
  set_target_properties(link_check_${m} PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                   ${CMAKE_BINARY_DIR}/link_check)
endforeach()

set(base_modules core geometry render io eval)
set(base_objects)
foreach(m ${base_modules})
  list(APPEND base_objects $<TARGET_OBJECTS:scenepose_mod_${m}>)
endforeach()
add_library(scenepose_base STATIC ${base_objects})
target_include_directories(scenepose_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(scenepose_base
  PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings
  PRIVATE liblzf::liblzf assimp::assimp ${OpenCV_LIBS} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json Threads::Threads)

set(lib_objects)
foreach(m ${modules})
  if(NOT m IN_LIST base_modules)
    list(APPEND lib_objects $<TARGET_OBJECTS:scenepose_mod_${m}>)
  endif()
endforeach()
add_library(scenepose_lib STATIC ${lib_objects})
target_include_directories(scenepose_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(scenepose_lib
  PUBLIC scenepose_base Eigen3::Eigen absl::status absl::statusor absl::strings
  # libsvm first: PCL's libpcl_ml carries its own copy of libsvm and exports the same C
  # symbols (svm_train, ...); linked after it, ours would silently run PCL's copy against
  # Debian's libsvm 3.24 header.
  PRIVATE ${LIBSVM_LIBRARY} ${LIBLINEAR_LIBRARY} ${PCL_LIBRARIES} ${OpenCV_LIBS} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
          Threads::Threads)
