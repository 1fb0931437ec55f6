# libFuzzer targets for the loaders that read user files. A separate project because it needs
# clang (-fsanitize=fuzzer); it compiles core's sources itself with the same sanitizers.
#   CC=clang-14 CXX=clang++-14 cmake -S fuzz -B build-fuzz && cmake --build build-fuzz
# or simply fuzz/run.sh TARGET SECONDS, which builds into build-fuzz first.
cmake_minimum_required(VERSION 3.25)
project(envmap_fuzz LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): CXX=clang++-14")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

find_package(embree 3 REQUIRED)
find_package(OpenImageIO REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc)
find_package(glm REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

set(SAN -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
set(CORE ${CMAKE_CURRENT_SOURCE_DIR}/../core)
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CORE}/*.cpp)
list(FILTER CORE_SOURCES EXCLUDE REGEX "_test\\.cpp$")
add_library(core_fuzz STATIC ${CORE_SOURCES})
target_include_directories(core_fuzz PUBLIC ${CORE})
target_include_directories(core_fuzz SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(core_fuzz PUBLIC ${SAN} -fsanitize=fuzzer-no-link)
target_link_libraries(core_fuzz PUBLIC OpenImageIO::OpenImageIO OpenEXR::OpenEXRCore embree glm::glm
  tinyobjloader::tinyobjloader nlohmann_json::nlohmann_json ${OpenCV_LIBS} Threads::Threads)

file(GLOB TARGETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src ${TARGETS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} fuzz_util.h)
  target_link_libraries(${name} PRIVATE core_fuzz)
  target_link_options(${name} PRIVATE ${SAN} -fsanitize=fuzzer)
endforeach()

# Writes the seed corpus with the project's own writers (fuzz/make_corpus.sh calls it).
add_executable(make_corpus make_corpus.cpp)
target_link_libraries(make_corpus PRIVATE core_fuzz)
target_link_options(make_corpus PRIVATE ${SAN})
