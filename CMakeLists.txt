cmake_minimum_required(VERSION 3.25)
# C is enabled because VTK, pulled in by PCL's CMake config, probes C compilers.
project(scenepose VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(SCENEPOSE_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(SCENEPOSE_BUILD_TESTS "Build the tests" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# The pipeline fuzz target (tests/fuzz/pipeline_fuzz.cc, scripts/fuzz.sh): everything built by
# clang with libFuzzer's coverage, ASan and UBSan. Configure with CC=clang CXX=clang++.
option(SCENEPOSE_FUZZ "Instrument everything for libFuzzer and build pipeline_fuzz (clang)" OFF)
if(SCENEPOSE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SCENEPOSE_FUZZ needs clang (libFuzzer): CC=clang CXX=clang++ cmake ...")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g -O1)
  add_link_options(-fsanitize=address,undefined)
endif()

if(SCENEPOSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  # Eigen turns off "malloc is already 16-byte aligned" when it sees __SANITIZE_ADDRESS__ and
  # then frees with its own offset-byte scheme, while Debian's PCL (built without ASan) hands us
  # Eigen memory from plain malloc: freeing it here read before the block (heap-buffer-overflow
  # in handmade_aligned_free). ASan's malloc is 16-byte aligned on x86-64, so say so and agree
  # with the libraries.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  # Debian's PCL is built as C++14, where PCL_MAKE_ALIGNED_OPERATOR_NEW gives its classes an
  # operator new / delete on malloc / free; in our C++17 code Eigen leaves those out (C++17
  # aligns new itself), so a cloud PCL new'd is freed here with the global operator delete:
  # alloc-dealloc-mismatch (benign with glibc, where operator delete calls free, so release
  # builds keep C++17's). Seen in SupervoxelClustering::makeSupervoxels; a 20-line program
  # shows it at -std=c++17 and not at c++14 or with this definition.
  add_compile_definitions(EIGEN_HAS_CXX17_OVERALIGN=0)
endif()

# Warnings for our own code only (third-party headers are included as SYSTEM).
set(SCENEPOSE_WARNINGS -Wall -Wextra)

# --- dependencies, all from Debian 12 ---------------------------------------------------------
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl CONFIG REQUIRED)
# Debian ships no protobuf CMake config: CMake's FindProtobuf module finds it.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(PCL 1.13 REQUIRED COMPONENTS common io features kdtree search filters recognition segmentation)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs features2d flann calib3d)
find_package(liblzf CONFIG REQUIRED)  # PCD binary_compressed (io/point_files), Debian liblzf-dev
find_package(assimp CONFIG REQUIRED)  # OBJ, glTF / GLB, STL meshes (io/mesh_import), libassimp-dev
find_package(spdlog REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
# libsvm has no CMake or pkg-config file in Debian.
find_path(LIBSVM_INCLUDE_DIR libsvm/svm.h REQUIRED)
find_library(LIBSVM_LIBRARY NAMES svm REQUIRED)
# liblinear (Debian's liblinear-dev): the fast solver of the same linear SVMs.
find_path(LIBLINEAR_INCLUDE_DIR linear.h REQUIRED)
find_library(LIBLINEAR_LIBRARY NAMES linear REQUIRED)

execute_process(COMMAND git describe --always --dirty --tags
                WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE SCENEPOSE_GIT_VERSION OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(NOT SCENEPOSE_GIT_VERSION)
  set(SCENEPOSE_GIT_VERSION "unknown")
endif()

add_subdirectory(proto)
add_subdirectory(lib)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(tools)

if(SCENEPOSE_FUZZ)
  add_executable(pipeline_fuzz tests/fuzz/pipeline_fuzz.cc)
  target_link_libraries(pipeline_fuzz PRIVATE scenepose_wire_pipeline)
  target_include_directories(pipeline_fuzz PRIVATE tests/fuzz)
  target_link_options(pipeline_fuzz PRIVATE -fsanitize=fuzzer)
endif()

if(SCENEPOSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests)
  add_subdirectory(bench)
endif()
