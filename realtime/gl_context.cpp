#include "gl_context.h"

#include <cstring>
#include <string>

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "error.h"
#include "gl.h"

namespace envmap {

GlInfo current_gl_info() {
  GlInfo info;
  auto str = [](GLenum name) {
    const GLubyte* s = glGetString(name);
    return s ? std::string(reinterpret_cast<const char*>(s)) : std::string();
  };
  info.version = str(GL_VERSION);
  info.renderer = str(GL_RENDERER);
  info.vendor = str(GL_VENDOR);
  glGetIntegerv(GL_MAJOR_VERSION, &info.major);
  glGetIntegerv(GL_MINOR_VERSION, &info.minor);
  return info;
}

static std::string egl_error_name(EGLint e) {
  switch (e) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    default: return "EGL error " + std::to_string(e);
  }
}

HeadlessContext::HeadlessContext() {
  const char* hint = "no EGL device: needs Mesa's EGL (libegl-mesa0, libgl1-mesa-dri) with the surfaceless platform";
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!client_ext || !std::strstr(client_ext, "EGL_MESA_platform_surfaceless"))
    throw Error("EGL", std::string(hint) + " (EGL_MESA_platform_surfaceless is not offered)");
  EGLDisplay dpy = eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (dpy == EGL_NO_DISPLAY) throw Error("EGL", std::string(hint) + " (eglGetPlatformDisplay: " + egl_error_name(eglGetError()) + ")");
  EGLint major = 0, minor = 0;
  if (!eglInitialize(dpy, &major, &minor))
    throw Error("EGL", std::string(hint) + " (eglInitialize: " + egl_error_name(eglGetError()) + ")");
  display_ = dpy;
  if (!eglBindAPI(EGL_OPENGL_API)) {
    eglTerminate(dpy);
    throw Error("EGL", "the EGL display offers no desktop OpenGL (eglBindAPI: " + egl_error_name(eglGetError()) + ")");
  }
  // Surfaceless: the config only has to be renderable with desktop GL; we draw into FBOs.
  const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint count = 0;
  if (!eglChooseConfig(dpy, config_attribs, &config, 1, &count) || count < 1) config = EGL_NO_CONFIG_KHR;
  EGLContext ctx = EGL_NO_CONTEXT;
  for (int version : {45, 33}) {
    const EGLint attribs[] = {EGL_CONTEXT_MAJOR_VERSION, version / 10, EGL_CONTEXT_MINOR_VERSION, version % 10,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    ctx = eglCreateContext(dpy, config, EGL_NO_CONTEXT, attribs);
    if (ctx != EGL_NO_CONTEXT) break;
  }
  if (ctx == EGL_NO_CONTEXT) {
    EGLint e = eglGetError();
    eglTerminate(dpy);
    throw Error("EGL", "cannot create an OpenGL 4.5 or 3.3 core context (eglCreateContext: " + egl_error_name(e) + ")");
  }
  context_ = ctx;
  if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
    EGLint e = eglGetError();
    eglDestroyContext(dpy, ctx);
    eglTerminate(dpy);
    throw Error("EGL", "cannot make a surfaceless context current (eglMakeCurrent: " + egl_error_name(e) + ")");
  }
  info_ = current_gl_info();
  if (info_.renderer.empty()) {
    eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(dpy, ctx);
    eglTerminate(dpy);
    throw Error("EGL", "the context answers no GL_RENDERER: libOpenGL is not dispatching to it");
  }
}

HeadlessContext::~HeadlessContext() {
  EGLDisplay dpy = display_;
  eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  eglDestroyContext(dpy, static_cast<EGLContext>(context_));
  eglTerminate(dpy);
  eglReleaseThread();
}

static std::string g_glfw_error;
static void on_glfw_error(int, const char* description) { g_glfw_error = description ? description : "unknown GLFW error"; }

Window::Window(int width, int height, const std::string& title) {
  glfwSetErrorCallback(on_glfw_error);
  if (!glfwInit()) throw Error("GLFW", "cannot initialise (is there a display? try xvfb-run -a): " + g_glfw_error);
  glfwWindowHint(GLFW_CLIENT_API, GLFW_OPENGL_API);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  for (int version : {45, 33}) {
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, version / 10);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, version % 10);
    window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
    if (window_) break;
  }
  if (!window_) {
    glfwTerminate();
    throw Error("GLFW", "cannot open a window with an OpenGL 4.5 or 3.3 core context: " + g_glfw_error);
  }
  glfwMakeContextCurrent(window_);
  glfwSwapInterval(0);
  info_ = current_gl_info();
}

Window::~Window() {
  glfwDestroyWindow(window_);
  glfwTerminate();
}

bool Window::should_close() const { return glfwWindowShouldClose(window_); }

void Window::swap_and_poll() {
  glfwSwapBuffers(window_);
  glfwPollEvents();
}

void Window::framebuffer_size(int& width, int& height) const { glfwGetFramebufferSize(window_, &width, &height); }

}  // namespace envmap
