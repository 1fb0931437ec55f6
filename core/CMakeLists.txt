# core: what more than one program needs (scene, images, cube maps, meshes, Embree, metrics, CLI).
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER CORE_SOURCES EXCLUDE REGEX "_test\\.cpp$")
add_library(envmap_core STATIC ${CORE_SOURCES})
target_include_directories(envmap_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(envmap_core PUBLIC
  OpenImageIO::OpenImageIO embree glm::glm tinyobjloader::tinyobjloader nlohmann_json::nlohmann_json
  ${OpenCV_LIBS} Threads::Threads)
target_include_directories(envmap_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(envmap_core PRIVATE OpenEXR::OpenEXRCore)  # image.cpp: EXR header validation

file(GLOB CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
envmap_add_tests(core_tests SOURCES ${CORE_TESTS} LIBS envmap_core)
