envmap_add_program(realtime LIBS OpenGL::OpenGL OpenGL::EGL glfw)

# The shaders are compiled into the binary, so an installed `realtime` needs no shader folder; the
# ENVMAP_SHADER_DIR environment variable makes it read shaders/*.glsl from disk instead (shader work
# without rebuilding, and the broken-shader test).
file(GLOB REALTIME_SHADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/*.vert ${PROJECT_SOURCE_DIR}/shaders/*.frag
  ${PROJECT_SOURCE_DIR}/shaders/*.glsl)
set(REALTIME_EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
add_custom_command(OUTPUT ${REALTIME_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${REALTIME_EMBEDDED} -DSHADER_DIR=${PROJECT_SOURCE_DIR}/shaders
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  DEPENDS ${REALTIME_SHADERS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_shaders.cmake
  COMMENT "Embedding shaders/ into the realtime binary" VERBATIM)
target_sources(realtime_stages PRIVATE ${REALTIME_EMBEDDED})
target_include_directories(realtime_stages PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
