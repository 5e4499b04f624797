add_executable(scenepose-client client_main.cc frame_source.cc load.cc)
target_link_libraries(scenepose-client PRIVATE scenepose_convert gRPC::grpc++ CLI11::CLI11
                      nlohmann_json::nlohmann_json)
target_compile_options(scenepose-client PRIVATE ${SCENEPOSE_WARNINGS})
target_include_directories(scenepose-client PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
