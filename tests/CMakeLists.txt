# Unit and integration tests. Tests that read ../shared/data skip with a message when it is
# absent.
set(SCENEPOSE_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "shared test data")
if(NOT IS_DIRECTORY "${SCENEPOSE_SHARED_DATA}")
  message(STATUS "scenepose: ${SCENEPOSE_SHARED_DATA} not found; tests on the real data will be "
                 "skipped (set -DSCENEPOSE_SHARED_DATA=... to point at it)")
endif()

# Per-test ctest timeouts, in release seconds: a sanitizer build runs several times slower, so
# they scale as the tests' own deadlines do (tests/time_scale.h).
if(SCENEPOSE_SANITIZE OR SCENEPOSE_FUZZ)
  set(SCENEPOSE_TEST_TIME_SCALE 5)
else()
  set(SCENEPOSE_TEST_TIME_SCALE 1)
endif()
function(scenepose_timeout out seconds)
  math(EXPR scaled "${seconds} * ${SCENEPOSE_TEST_TIME_SCALE}")
  set(${out} ${scaled} PARENT_SCOPE)
endfunction()
scenepose_timeout(SCENEPOSE_TIMEOUT_600 600)

function(scenepose_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE scenepose_lib GTest::gtest_main)
  target_compile_options(${name} PRIVATE ${SCENEPOSE_WARNINGS})
  target_compile_definitions(${name} PRIVATE SCENEPOSE_SHARED_DATA="${SCENEPOSE_SHARED_DATA}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${SCENEPOSE_TIMEOUT_600})
endfunction()
include(GoogleTest)

scenepose_test(core_test core/core_test.cc)
scenepose_test(io_test io/io_test.cc io/mesh_import_test.cc)
# Our PCD / PLY readers against PCL 1.13's io (which the library itself no longer uses).
scenepose_test(point_files_test io/point_files_test.cc)
target_include_directories(point_files_test SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(point_files_test PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(point_files_test PRIVATE ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES})
scenepose_test(geometry_test geometry/geometry_test.cc)
scenepose_test(render_test render/render_test.cc)
scenepose_test(synth_test synth/synth_test.cc synth/sensor_and_sets_test.cc synth/kinect_statistics_test.cc
               synth/decoys_test.cc)
scenepose_test(eval_test eval/pose_metric_test.cc eval/evaluator_test.cc)
scenepose_test(model_test model/model_bundle_test.cc)
scenepose_test(pipeline_test pipeline/pipeline_test.cc)
scenepose_test(segmentation_test segmentation/pooling_and_codes_test.cc segmentation/midlevel_test.cc)
scenepose_test(hierarchical_test segmentation/hierarchical_test.cc pipelines/hierarchical/hierarchical_pipeline_test.cc)
scenepose_test(registration_test registration/obj_rec_ransac_test.cc)
scenepose_test(milk_test registration/milk_test.cc)
scenepose_test(ppf_test registration/ppf_test.cc)
# Uses PCL's headers itself: a known-answer case of PCL 1.13's ORROctreeZProjection.
scenepose_test(pcl_zprojection_test registration/pcl_zprojection_test.cc)
target_include_directories(pcl_zprojection_test SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(pcl_zprojection_test PRIVATE ${PCL_RECOGNITION_LIBRARIES} ${PCL_COMMON_LIBRARIES})
scenepose_test(verification_test verification/verification_test.cc)
scenepose_test(textured_test textured/sorsac_test.cc textured/images_test.cc pipelines/textured/textured_pipeline_test.cc
               pipelines/textured/uv_textured_test.cc)
target_link_libraries(textured_test PRIVATE ${OpenCV_LIBS})  # homographies for the 2-D image checks

# The proto <-> lib boundary.
add_executable(wire_test wire/pipeline_codec_test.cc)
target_link_libraries(wire_test PRIVATE scenepose_wire_pipeline GTest::gtest_main)
target_compile_options(wire_test PRIVATE ${SCENEPOSE_WARNINGS})
gtest_discover_tests(wire_test DISCOVERY_TIMEOUT 60)

# Loopback integration tests of the service (in-process server, C++ stubs).
add_executable(server_test server/server_test.cc server/stream_security_test.cc server/hardening_test.cc)
target_link_libraries(server_test PRIVATE scenepose_service scenepose_client GTest::gtest_main)
target_compile_options(server_test PRIVATE ${SCENEPOSE_WARNINGS})
target_compile_definitions(server_test PRIVATE SCENEPOSE_SHARED_DATA="${SCENEPOSE_SHARED_DATA}")
target_include_directories(server_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/server)
gtest_discover_tests(server_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${SCENEPOSE_TIMEOUT_600})

# A fifth pipeline added as docs/architecture.md says: its folder (tests/pipelines/toy) and one
# line in the registry. The registry here is lib/pipelines/registry.cc with that line added, so
# the test proves the line is all it takes; its RegisteredPipelines() is the executable's own,
# and the linker then takes nothing from scenepose_lib's registry object.
set(toy_registry_in ${CMAKE_SOURCE_DIR}/lib/pipelines/registry.cc)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${toy_registry_in})
file(READ ${toy_registry_in} toy_registry)
string(REPLACE "#include \"pipelines/registry.h\"\n"
               "#include \"pipelines/registry.h\"\n#include \"toy_pipeline.h\"\n" toy_registry
               "${toy_registry}")
string(REGEX REPLACE "\n  };\n  return kinds;" "\n      ToyKind(),\n  };\n  return kinds;"
                     toy_registry "${toy_registry}")
if(NOT toy_registry MATCHES "ToyKind\\(\\)," OR NOT toy_registry MATCHES "toy_pipeline.h")
  message(FATAL_ERROR "tests/CMakeLists.txt: cannot add the toy's line to ${toy_registry_in}")
endif()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/toy_registry.cc "${toy_registry}")
add_executable(toy_pipeline_test pipelines/toy/toy_test.cc pipelines/toy/toy_pipeline.cc
                                 ${CMAKE_CURRENT_BINARY_DIR}/toy_registry.cc)
target_link_libraries(toy_pipeline_test PRIVATE scenepose_service scenepose_client
                      GTest::gtest_main)
target_compile_options(toy_pipeline_test PRIVATE ${SCENEPOSE_WARNINGS})
target_compile_definitions(toy_pipeline_test PRIVATE SCENEPOSE_SHARED_DATA="${SCENEPOSE_SHARED_DATA}")
target_include_directories(toy_pipeline_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                           ${CMAKE_CURRENT_SOURCE_DIR}/server ${CMAKE_CURRENT_SOURCE_DIR}/pipelines/toy)
gtest_discover_tests(toy_pipeline_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${SCENEPOSE_TIMEOUT_600})

# scenepose-server as a subprocess (start-up refusal, SIGTERM drain).
add_executable(server_process_test server/server_process_test.cc)
target_link_libraries(server_process_test PRIVATE scenepose_service GTest::gtest_main)
target_compile_options(server_process_test PRIVATE ${SCENEPOSE_WARNINGS})
target_compile_definitions(server_process_test PRIVATE SCENEPOSE_SHARED_DATA="${SCENEPOSE_SHARED_DATA}"
                           SCENEPOSE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
target_include_directories(server_process_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/server)
add_dependencies(server_process_test scenepose-server)
gtest_discover_tests(server_process_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${SCENEPOSE_TIMEOUT_600})

# The same service from Python (Debian's python3-grpcio belongs to /usr/bin/python3).
add_test(NAME python_client_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server/python_client_test.py
                 --bin-dir ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --python-dir ${CMAKE_BINARY_DIR}/python)
set_tests_properties(python_client_test PROPERTIES TIMEOUT ${SCENEPOSE_TIMEOUT_600})

# The Python client package (client/python) against scenepose-server processes (plaintext,
# mutual TLS + tokens) and an in-process fake.
add_test(NAME python_package_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server/python_package_test.py
                 --bin-dir ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --python-dir ${CMAKE_BINARY_DIR}/python)
set_tests_properties(python_package_test PROPERTIES TIMEOUT ${SCENEPOSE_TIMEOUT_600})

# scenepose-client load against server processes (sweep, round-robin, overload).
add_test(NAME load_client_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server/load_client_test.py
                 --bin-dir ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
scenepose_timeout(t 1800)
set_tests_properties(load_client_test PROPERTIES TIMEOUT ${t})  # the asan build takes seconds a frame

# scenepose-client view in Debian's headless chromium against a server on loopback; the
# screenshot it saves (build/view_screenshot.png) is for people, not committed.
add_test(NAME view_browser_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server/view_browser_test.py
                 --bin-dir ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --out-dir ${CMAKE_BINARY_DIR})
scenepose_timeout(t 1200)
set_tests_properties(view_browser_test PROPERTIES TIMEOUT ${t})

# Two server processes behind Debian's nginx with docker/nginx.conf (grpc_pass, round-robin).
add_test(NAME nginx_balance_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server/nginx_balance_test.py
                 --bin-dir ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
scenepose_timeout(t 1800)
set_tests_properties(nginx_balance_test PROPERTIES TIMEOUT ${t})

# The dependency arrows of DESIGN.md on the #include lines, and a client binary without
# server or pipeline code.
add_test(NAME layers_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.py ${CMAKE_SOURCE_DIR}
                 ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/scenepose-client)

# The tree formatted with its own .clang-format (the check first proves it fails on an
# unformatted line).
add_test(NAME format_test COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check-format.sh --self-test)

# The offline tools through their command lines.
add_test(NAME tools_cli_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/tools_cli_test.py
                 --bin-dir ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --shared-data ${SCENEPOSE_SHARED_DATA})
scenepose_timeout(t 900)
set_tests_properties(tools_cli_test PROPERTIES TIMEOUT ${t})

