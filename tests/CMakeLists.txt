# Unit and integration tests. Tests that read ../shared/data skip with a message when it is
# absent.
set(SCENEPOSE_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "shared test data")

function(scenepose_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE scenepose_lib GTest::gtest_main)
  target_compile_options(${name} PRIVATE ${SCENEPOSE_WARNINGS})
  target_compile_definitions(${name} PRIVATE SCENEPOSE_SHARED_DATA="${SCENEPOSE_SHARED_DATA}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
include(GoogleTest)

scenepose_test(core_test core/core_test.cc)
scenepose_test(io_test io/io_test.cc)
scenepose_test(geometry_test geometry/geometry_test.cc)
scenepose_test(render_test render/render_test.cc)
scenepose_test(synth_test synth/synth_test.cc)
scenepose_test(eval_test eval/pose_metric_test.cc)
scenepose_test(model_test model/model_bundle_test.cc)
scenepose_test(pipeline_test pipeline/pipeline_test.cc)
scenepose_test(registration_test registration/obj_rec_ransac_test.cc)
scenepose_test(milk_test registration/milk_test.cc)
