# Benchmarks (Google Benchmark): speed is measured and reported here, never asserted in tests.
add_executable(scenepose-bench pipeline_bench.cc)
target_link_libraries(scenepose-bench PRIVATE scenepose_lib benchmark::benchmark)
target_compile_options(scenepose-bench PRIVATE ${SCENEPOSE_WARNINGS})
