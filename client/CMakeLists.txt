# scenepose_client: the C++ client library (connect, estimate, stream, reload; deadlines,
# bearer token, TLS, retries on UNAVAILABLE). scenepose-client is built on it.
add_library(scenepose_client STATIC scenepose_client.cc)
target_link_libraries(scenepose_client PUBLIC scenepose_proto gRPC::grpc++ absl::statusor)
target_include_directories(scenepose_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(scenepose_client PRIVATE ${SCENEPOSE_WARNINGS})

add_executable(scenepose-client client_main.cc frame_source.cc load.cc)
target_link_libraries(scenepose-client PRIVATE scenepose_client scenepose_wire gRPC::grpc++ CLI11::CLI11
                      nlohmann_json::nlohmann_json)
target_compile_options(scenepose-client PRIVATE ${SCENEPOSE_WARNINGS})
target_include_directories(scenepose-client PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
