# Benchmarks (Google Benchmark): speed is measured and reported here, never asserted in tests.
add_executable(scenepose-bench pipeline_bench.cc)
target_link_libraries(scenepose-bench PRIVATE scenepose_lib benchmark::benchmark CLI11::CLI11)
target_compile_options(scenepose-bench PRIVATE ${SCENEPOSE_WARNINGS})

add_executable(scenepose-track-bench track_bench.cc)
target_link_libraries(scenepose-track-bench PRIVATE scenepose_lib CLI11::CLI11)
target_compile_options(scenepose-track-bench PRIVATE ${SCENEPOSE_WARNINGS})
