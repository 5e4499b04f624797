# scenepose_proto: generated C++ messages and gRPC stubs for the wire contract and for the
# standard health protocol. Only server/ and client/ link it; lib/ never sees a generated header.
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(PY_DIR ${CMAKE_BINARY_DIR}/python)
file(MAKE_DIRECTORY ${GEN_DIR} ${PY_DIR})
get_target_property(GRPC_CPP_PLUGIN gRPC::grpc_cpp_plugin LOCATION)
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)

set(PROTOS scenepose/v1/perception grpc/health/v1/health google/rpc/status google/rpc/error_details)
set(GEN_SRCS)
set(PY_OUTS)
foreach(p ${PROTOS})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/${p}.proto)
  set(cc ${GEN_DIR}/${p}.pb.cc ${GEN_DIR}/${p}.grpc.pb.cc)
  add_custom_command(
    OUTPUT ${cc} ${GEN_DIR}/${p}.pb.h ${GEN_DIR}/${p}.grpc.pb.h
    COMMAND ${Protobuf_PROTOC_EXECUTABLE} --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
            --cpp_out=${GEN_DIR} --grpc_out=${GEN_DIR}
            --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} ${src}
    DEPENDS ${src}
    COMMENT "protoc: ${p}.proto (C++)")
  list(APPEND GEN_SRCS ${cc})
  # Python stubs for the Python client and its integration test (grpcio from Debian;
  # Debian's grpc-tools is years old, so protoc runs with grpc_python_plugin). The health
  # and google.rpc stubs are C++ only: generated Python 'grpc.health' / 'google' packages
  # would shadow grpcio's and protobuf's.
  if(p MATCHES "^(grpc|google)/")
    continue()
  endif()
  set(py ${PY_DIR}/${p}_pb2.py ${PY_DIR}/${p}_pb2_grpc.py)
  add_custom_command(
    OUTPUT ${py}
    COMMAND ${Protobuf_PROTOC_EXECUTABLE} --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
            --python_out=${PY_DIR} --grpc_out=${PY_DIR}
            --plugin=protoc-gen-grpc=${GRPC_PYTHON_PLUGIN} ${src}
    DEPENDS ${src}
    COMMENT "protoc: ${p}.proto (Python)")
  list(APPEND PY_OUTS ${py})
endforeach()

add_library(scenepose_proto STATIC ${GEN_SRCS})
target_include_directories(scenepose_proto SYSTEM PUBLIC ${GEN_DIR})
target_link_libraries(scenepose_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
add_custom_target(scenepose_proto_python ALL DEPENDS ${PY_OUTS})

# The wire module (proto/wire/): every conversion between the wire and lib types, and every
# status crossing into gRPC (ToGrpcStatus). scenepose_wire: frames and detections, the rich
# error details; shared by the server and the client (which links no pipeline and no server code).
add_library(scenepose_wire STATIC wire/frame_codec.cc wire/error_details.cc)
target_include_directories(scenepose_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(scenepose_wire PUBLIC scenepose_proto scenepose_base gRPC::grpc++)

# scenepose_wire_pipeline: the rest of the wire module, request options and results between the
# wire and the pipeline library's types. The same folder, a second archive only so that the
# client, which links scenepose_wire alone, keeps no pipeline, PCL or OpenCV on its link line
# (tests/layers/check_layers.py checks its binary).
add_library(scenepose_wire_pipeline STATIC wire/pipeline_codec.cc wire/vocabulary.cc)
target_link_libraries(scenepose_wire_pipeline PUBLIC scenepose_wire scenepose_lib scenepose_proto)
target_compile_options(scenepose_wire PRIVATE ${SCENEPOSE_WARNINGS})
target_compile_options(scenepose_wire_pipeline PRIVATE ${SCENEPOSE_WARNINGS})
