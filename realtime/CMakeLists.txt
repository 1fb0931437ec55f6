envmap_add_program(realtime LIBS OpenGL::OpenGL OpenGL::EGL glfw)
