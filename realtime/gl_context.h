#pragma once
// OpenGL contexts: headless through EGL on Mesa's surfaceless platform (no X server, no GPU needed),
// or a GLFW window. Both ask for 4.5 core and fall back to 3.3 core.
#include <memory>
#include <string>

struct GLFWwindow;

namespace envmap {

struct GlInfo {
  std::string version, renderer, vendor;
  int major = 0, minor = 0;
};
GlInfo current_gl_info();

// A surfaceless EGL context, current on the calling thread for its lifetime. Throws Error naming
// EGL and the failing step when there is no usable EGL display or context.
class HeadlessContext {
 public:
  HeadlessContext();
  ~HeadlessContext();
  HeadlessContext(const HeadlessContext&) = delete;
  HeadlessContext& operator=(const HeadlessContext&) = delete;
  const GlInfo& info() const { return info_; }

 private:
  void* display_ = nullptr;
  void* context_ = nullptr;
  GlInfo info_;
};

// A GLFW window with a current context. Throws Error when GLFW or the context cannot start.
class Window {
 public:
  Window(int width, int height, const std::string& title);
  ~Window();
  Window(const Window&) = delete;
  Window& operator=(const Window&) = delete;
  GLFWwindow* handle() const { return window_; }
  const GlInfo& info() const { return info_; }
  bool should_close() const;
  void swap_and_poll();
  void framebuffer_size(int& width, int& height) const;

 private:
  GLFWwindow* window_ = nullptr;
  GlInfo info_;
};

}  // namespace envmap
