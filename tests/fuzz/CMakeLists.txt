# libFuzzer target over the request decoding and validation path: wire bytes -> EstimateRequest
# -> FrameFromProto (PNG / JPEG / raw decoding, sizes, intrinsics, registration of colour) ->
# RequestFromProto. A project of its own, built with Debian's clang by scripts/fuzz.sh, from
# only the sources on that path (no PCL, no pipelines), so it builds in about a minute.
cmake_minimum_required(VERSION 3.25)
project(scenepose_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz target needs clang (libFuzzer): CXX=clang++ cmake ...")
endif()

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs)

set(GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${GEN})
add_custom_command(
  OUTPUT ${GEN}/scenepose/v1/perception.pb.cc ${GEN}/scenepose/v1/perception.pb.h
  COMMAND ${Protobuf_PROTOC_EXECUTABLE} --proto_path=${ROOT}/proto --cpp_out=${GEN}
          ${ROOT}/proto/scenepose/v1/perception.proto
  DEPENDS ${ROOT}/proto/scenepose/v1/perception.proto)

# Everything the fuzzer reaches is instrumented for coverage and checked by ASan + UBSan.
set(FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1)
add_library(decode_path STATIC
  ${GEN}/scenepose/v1/perception.pb.cc
  ${ROOT}/proto/wire/pipeline_codec.cc
  ${ROOT}/proto/wire/frame_codec.cc
  ${ROOT}/lib/core/frame.cc
  ${ROOT}/lib/core/geometry_types.cc
  ${ROOT}/lib/core/intrinsics.cc
  ${ROOT}/lib/io/image_io.cc
  ${ROOT}/lib/geometry/support_workspace.cc
  ${ROOT}/lib/pipeline/pipeline_request.cc
  ${ROOT}/lib/verification/verification_mode.cc)
target_include_directories(decode_path PUBLIC ${ROOT}/lib ${ROOT}/server ${ROOT}/proto)
target_include_directories(decode_path SYSTEM PUBLIC ${GEN})
target_compile_options(decode_path PUBLIC ${FUZZ_FLAGS})
target_link_libraries(decode_path PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings
                      protobuf::libprotobuf gRPC::grpc++ ${OpenCV_LIBS})

add_executable(request_fuzz request_fuzz.cc)
target_link_libraries(request_fuzz PRIVATE decode_path)
target_link_options(request_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)

# model_fuzz: object model files (PLY, PCD, OBJ, glTF / GLB, STL) through LoadModel, Assimp
# included (Debian's, not instrumented: its crashes are found, its overflows are not).
find_package(assimp CONFIG REQUIRED)
find_package(liblzf CONFIG REQUIRED)
add_library(model_path STATIC
  ${ROOT}/lib/io/model_io.cc
  ${ROOT}/lib/io/point_files.cc
  ${ROOT}/lib/io/mesh_import.cc)
target_link_libraries(model_path PUBLIC decode_path PRIVATE assimp::assimp liblzf::liblzf)
add_executable(model_fuzz model_fuzz.cc)
target_link_libraries(model_fuzz PRIVATE model_path)
target_link_options(model_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
