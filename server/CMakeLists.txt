# scenepose_service: the service and worker pool, a library so tests can link it.
add_library(scenepose_service STATIC perception_service.cc server_runner.cc worker_pool.cc core_share.cc admin_service.cc metrics.cc)
target_link_libraries(scenepose_service PUBLIC scenepose_wire_pipeline gRPC::grpc++ gRPC::grpc++_reflection spdlog::spdlog Threads::Threads
                      PRIVATE prometheus-cpp::pull prometheus-cpp::core)
target_include_directories(scenepose_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(scenepose_service PRIVATE ${SCENEPOSE_WARNINGS})

add_executable(scenepose-server server_main.cc)
target_link_libraries(scenepose-server PRIVATE scenepose_service scenepose_tool_common CLI11::CLI11)
target_compile_definitions(scenepose-server PRIVATE SCENEPOSE_VERSION="${PROJECT_VERSION}+${SCENEPOSE_GIT_VERSION}")
target_compile_options(scenepose-server PRIVATE ${SCENEPOSE_WARNINGS})
