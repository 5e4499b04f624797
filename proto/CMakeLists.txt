# scenepose_proto: generated C++ messages and gRPC stubs. Only server/ and client/ link it;
# lib/ never sees a generated header.
set(PROTO_SRC ${CMAKE_CURRENT_SOURCE_DIR}/scenepose/v1/perception.proto)
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${GEN_DIR})
set(GEN_SRCS
    ${GEN_DIR}/scenepose/v1/perception.pb.cc
    ${GEN_DIR}/scenepose/v1/perception.grpc.pb.cc)
set(GEN_HDRS
    ${GEN_DIR}/scenepose/v1/perception.pb.h
    ${GEN_DIR}/scenepose/v1/perception.grpc.pb.h)
get_target_property(GRPC_CPP_PLUGIN gRPC::grpc_cpp_plugin LOCATION)
add_custom_command(
  OUTPUT ${GEN_SRCS} ${GEN_HDRS}
  COMMAND ${Protobuf_PROTOC_EXECUTABLE}
          --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
          --cpp_out=${GEN_DIR} --grpc_out=${GEN_DIR}
          --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
          ${PROTO_SRC}
  DEPENDS ${PROTO_SRC}
  COMMENT "protoc: perception.proto (C++)")
add_library(scenepose_proto STATIC ${GEN_SRCS})
target_include_directories(scenepose_proto SYSTEM PUBLIC ${GEN_DIR})
target_link_libraries(scenepose_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# Python stubs for the Python client and its integration test (grpcio from Debian; Debian's
# grpc-tools is too old, so protoc runs with grpc_python_plugin).
set(PY_DIR ${CMAKE_BINARY_DIR}/python)
file(MAKE_DIRECTORY ${PY_DIR})
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
add_custom_command(
  OUTPUT ${PY_DIR}/scenepose/v1/perception_pb2.py ${PY_DIR}/scenepose/v1/perception_pb2_grpc.py
  COMMAND ${Protobuf_PROTOC_EXECUTABLE}
          --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
          --python_out=${PY_DIR} --grpc_out=${PY_DIR}
          --plugin=protoc-gen-grpc=${GRPC_PYTHON_PLUGIN}
          ${PROTO_SRC}
  DEPENDS ${PROTO_SRC}
  COMMENT "protoc: perception.proto (Python)")
add_custom_target(scenepose_proto_python ALL
  DEPENDS ${PY_DIR}/scenepose/v1/perception_pb2.py ${PY_DIR}/scenepose/v1/perception_pb2_grpc.py)
