cmake_minimum_required(VERSION 3.25)
project(envmap LANGUAGES C CXX)

# Surgical-simulator environment mapping: bake (frames -> cube map), rt-reference (Embree
# path tracer, the ground truth), realtime (GLSL renderer), and the comparison between them.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(ENVMAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
add_compile_options(-Wall -Wextra)
if(ENVMAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Every dependency is a Debian package.
find_package(embree 3 REQUIRED)
find_package(OpenImageIO REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio video features2d calib3d stitching photo)
find_package(glm REQUIRED)
find_package(glfw3 3.3 REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(Threads REQUIRED)
find_package(GTest REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)  # bake's sparse least squares (mosaic_local.cpp)

enable_testing()
include(GoogleTest)

# One test executable per folder, built from its *_test.cpp files and registered with ctest.
function(envmap_add_tests name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_SOURCES)
    return()
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    ENVMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    ENVMAP_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    ENVMAP_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  set(labels unit)
  if(T_LABELS)
    set(labels ${T_LABELS})
  endif()
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR}
    PROPERTIES LABELS "${labels}" TIMEOUT 600)
endfunction()

# A program folder: main.cpp (argument dispatch only), stage sources compiled once into an object
# library that the program and the folder's *_test.cpp executable both link.
function(envmap_add_program name)
  cmake_parse_arguments(P "" "" "LIBS;TEST_LABELS" ${ARGN})
  string(REPLACE "-" "_" lib ${name})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  list(FILTER srcs EXCLUDE REGEX "(_test|/main|_bench|_fuzz)\\.cpp$")
  if(srcs)
    add_library(${lib}_stages OBJECT ${srcs})
    target_link_libraries(${lib}_stages PUBLIC envmap_core ${P_LIBS})
  else()
    add_library(${lib}_stages INTERFACE)
    target_link_libraries(${lib}_stages INTERFACE envmap_core ${P_LIBS})
  endif()
  add_executable(${name} main.cpp)
  target_link_libraries(${name} PRIVATE ${lib}_stages)
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
  envmap_add_tests(${lib}_tests SOURCES ${tests} LIBS ${lib}_stages LABELS ${P_TEST_LABELS})
endfunction()

add_subdirectory(core)
add_subdirectory(bake)
add_subdirectory(rt-reference)
add_subdirectory(realtime)
add_subdirectory(tests)
