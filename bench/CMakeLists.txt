# Benchmarks (Google Benchmark): speed is measured and reported here, never asserted in tests.
add_executable(scenepose-bench pipeline_bench.cc)
target_link_libraries(scenepose-bench PRIVATE scenepose_lib benchmark::benchmark CLI11::CLI11)
target_compile_options(scenepose-bench PRIVATE ${SCENEPOSE_WARNINGS})

add_executable(scenepose-track-bench track_bench.cc)
target_link_libraries(scenepose-track-bench PRIVATE scenepose_lib CLI11::CLI11)
target_compile_options(scenepose-track-bench PRIVATE ${SCENEPOSE_WARNINGS})

# OpenCV's and PCL's plain point-pair-feature recognisers on the same frames as ours (peers).
# OpenCV's surface_matching module is in Debian's libopencv-contrib-dev.
find_package(OpenCV 4.6 REQUIRED COMPONENTS surface_matching)
add_executable(scenepose-ppf-peers ppf_peers.cc)
target_include_directories(scenepose-ppf-peers SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(scenepose-ppf-peers PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(scenepose-ppf-peers PRIVATE scenepose_lib CLI11::CLI11 opencv_surface_matching ${PCL_LIBRARIES})

# The machine's reference figure printed beside every benchmark row (scripts/benchmark-speed.sh).
add_executable(scenepose-reference reference.cc)
target_link_libraries(scenepose-reference PRIVATE Eigen3::Eigen CLI11::CLI11)
target_compile_options(scenepose-reference PRIVATE ${SCENEPOSE_WARNINGS})

# ICRA'16 Table II (a benchmark, not a test): hierarchical_tables --dataset DIR --models BUNDLE
add_executable(hierarchical_tables hierarchical_tables.cc)
target_link_libraries(hierarchical_tables PRIVATE scenepose_lib CLI11::CLI11)
target_compile_options(hierarchical_tables PRIVATE ${SCENEPOSE_WARNINGS})
# ICRA'16 Table I, UW-RGBD-like (a benchmark): hierarchical_ablation --models B --train V --test V
add_executable(hierarchical_ablation hierarchical_ablation.cc)
target_link_libraries(hierarchical_ablation PRIVATE scenepose_lib CLI11::CLI11)
target_compile_options(hierarchical_ablation PRIVATE ${SCENEPOSE_WARNINGS})
