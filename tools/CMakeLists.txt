# Offline tools, in-process (no server needed).
add_library(scenepose_tool_common STATIC tool_common.cc)
target_link_libraries(scenepose_tool_common PUBLIC scenepose_lib spdlog::spdlog CLI11::CLI11)
target_compile_options(scenepose_tool_common PRIVATE ${SCENEPOSE_WARNINGS})
target_include_directories(scenepose_tool_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(scenepose-synth synth_main.cc)
target_link_libraries(scenepose-synth PRIVATE scenepose_tool_common)
target_compile_options(scenepose-synth PRIVATE ${SCENEPOSE_WARNINGS})

add_executable(scenepose-train train_main.cc)
target_link_libraries(scenepose-train PRIVATE scenepose_tool_common)
target_compile_options(scenepose-train PRIVATE ${SCENEPOSE_WARNINGS})

add_executable(scenepose-eval eval_main.cc)
target_link_libraries(scenepose-eval PRIVATE scenepose_tool_common)
target_compile_options(scenepose-eval PRIVATE ${SCENEPOSE_WARNINGS})
