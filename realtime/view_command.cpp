// `realtime view SCENE [--mode M] [--screenshot FILE --frames N]`: the interactive window (GLFW).
// With --screenshot it draws N frames, saves the last one and exits (for tests under xvfb-run).
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include "camera_controls.h"
#include "cli.h"
#include "error.h"
#include "gl_context.h"
#include "renderer.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

const char* kKeys =
    "realtime view keys:\n"
    "  1 2 3 4 5      mode local / seed / ibl / ibl-noao / ibl-sampled\n"
    "  B              background skybox <-> skydome\n"
    "  left drag      orbit about the target (fly mode: look around)\n"
    "  right/middle   pan\n"
    "  wheel          zoom\n"
    "  F              orbit <-> fly mode;  W A S D Q E  fly forward/left/back/right/down/up\n"
    "  + -            display exposure (view only; screenshots stay linear)\n"
    "  P or F12       screenshot (realtime_screenshot_N.png in the current folder)\n"
    "  R              reset the camera;  H  print these keys;  Esc  quit\n";

struct ViewState {
  const SceneData* data = nullptr;
  CameraControls controls{Camera()};
  Mode mode = Mode::kSeed;
  Background background = Background::kSkybox;
  bool fly = false;
  bool dragging_left = false, dragging_right = false;
  double last_x = 0, last_y = 0;
  float exposure = 1.0f;
  bool screenshot_requested = false;
  int screenshot_count = 0;
};

ViewState& state(GLFWwindow* w) { return *static_cast<ViewState*>(glfwGetWindowUserPointer(w)); }

void on_key(GLFWwindow* w, int key, int, int action, int) {
  if (action != GLFW_PRESS) return;
  ViewState& s = state(w);
  if (key >= GLFW_KEY_1 && key <= GLFW_KEY_5) {
    Mode m = kModes[key - GLFW_KEY_1];
    std::string missing = missing_ibl_data(*s.data, m);
    if (!missing.empty()) std::cerr << "realtime view: " << missing << "\n";
    else {
      s.mode = m;
      std::cerr << "realtime view: mode " << to_string(m) << "\n";
    }
  } else if (key == GLFW_KEY_B) {
    s.background = s.background == Background::kSkybox ? Background::kSkydome : Background::kSkybox;
    std::cerr << "realtime view: background " << to_string(s.background) << "\n";
  } else if (key == GLFW_KEY_F) {
    s.fly = !s.fly;
    std::cerr << "realtime view: " << (s.fly ? "fly" : "orbit") << " mode\n";
  } else if (key == GLFW_KEY_R) {
    s.controls.reset();
  } else if (key == GLFW_KEY_P || key == GLFW_KEY_F12) {
    s.screenshot_requested = true;
  } else if (key == GLFW_KEY_H) {
    std::cerr << kKeys;
  } else if (key == GLFW_KEY_EQUAL || key == GLFW_KEY_KP_ADD) {
    s.exposure *= 1.4142f;
  } else if (key == GLFW_KEY_MINUS || key == GLFW_KEY_KP_SUBTRACT) {
    s.exposure /= 1.4142f;
  } else if (key == GLFW_KEY_ESCAPE) {
    glfwSetWindowShouldClose(w, GLFW_TRUE);
  }
}

void on_mouse_button(GLFWwindow* w, int button, int action, int) {
  ViewState& s = state(w);
  bool down = action == GLFW_PRESS;
  if (button == GLFW_MOUSE_BUTTON_LEFT) s.dragging_left = down;
  else if (button == GLFW_MOUSE_BUTTON_RIGHT || button == GLFW_MOUSE_BUTTON_MIDDLE) s.dragging_right = down;
  glfwGetCursorPos(w, &s.last_x, &s.last_y);
}

void on_cursor(GLFWwindow* w, double x, double y) {
  ViewState& s = state(w);
  float dx = float(x - s.last_x), dy = float(y - s.last_y);
  s.last_x = x;
  s.last_y = y;
  if (s.dragging_left) {
    if (s.fly) s.controls.look(dx, dy);
    else s.controls.orbit(dx, dy);
  } else if (s.dragging_right) {
    s.controls.pan(dx, dy);
  }
}

void on_scroll(GLFWwindow* w, double, double dy) { state(w).controls.zoom(float(dy)); }

void save_screenshot(Framebuffer& fb, const fs::path& file) {
  Image rgba = fb.read_rgba();
  check_rendered_image(rgba, file.string());
  Image rgb(rgba.width, rgba.height, 3);
  for (int y = 0; y < rgb.height; ++y)
    for (int x = 0; x < rgb.width; ++x) rgb.set_rgb(x, y, rgba.rgb(x, y));
  write_image(file, rgb);
  std::cerr << "realtime view: screenshot " << file.string() << "\n";
}

int run_view(Args& args) {
  if (args.positional().size() != 1) throw Error("realtime view", "expected one scene file, got " + std::to_string(args.positional().size()));
  const std::string scene_file = args.positional()[0];
  const std::string mode_arg = args.get("--mode", "");
  const std::string screenshot = args.get("--screenshot", "");
  const long long frames = args.get_int("--frames", 0, 0, 1000000);
  args.finish();
  if (frames > 0 && screenshot.empty()) throw Error("--frames", "needs --screenshot FILE");
  if (!screenshot.empty()) {
    std::string ext = fs::path(screenshot).extension().string();
    if (ext != ".png" && ext != ".exr") throw Error(screenshot, "--screenshot must be a .png or .exr file");
    require_writable_parent(screenshot);
  }

  SceneData data = load_scene_data(load_scene(scene_file), true);  // any mode, switchable at run time
  ViewState s;
  s.data = &data;
  s.background = data.scene.background;
  // Default: the best mode the scene has data for.
  s.mode = missing_ibl_data(data, Mode::kIbl).empty() ? Mode::kIbl : Mode::kSeed;
  if (!mode_arg.empty()) {
    s.mode = parse_mode(mode_arg);
    std::string missing = missing_ibl_data(data, s.mode);
    if (!missing.empty()) throw Error(scene_file, missing);
  }
  // The window keeps the scene's aspect ratio, at most 1280 wide or 800 high.
  const Camera& cam = data.scene.camera;
  float fit = std::min({1.0f, 1280.0f / cam.width, 800.0f / cam.height});
  Window window(std::max(64, int(cam.width * fit)), std::max(64, int(cam.height * fit)), "realtime view: " + scene_file);
  std::cerr << "realtime view: " << window.info().renderer << ", OpenGL " << window.info().version << "\n" << kKeys;
  glfwSetWindowUserPointer(window.handle(), &s);
  glfwSetKeyCallback(window.handle(), on_key);
  glfwSetMouseButtonCallback(window.handle(), on_mouse_button);
  glfwSetCursorPosCallback(window.handle(), on_cursor);
  glfwSetScrollCallback(window.handle(), on_scroll);

  Renderer renderer(data);
  renderer.prepare(s.mode);
  Program display("fullscreen.vert", "display.frag");
  GLuint empty_vao = 0;
  glGenVertexArrays(1, &empty_vao);
  s.controls = CameraControls(cam);
  std::unique_ptr<Framebuffer> fb;
  auto last = std::chrono::steady_clock::now(), title_time = last;
  double frame_ms_sum = 0.0;
  int frame_ms_count = 0;
  for (long long frame = 0; !window.should_close(); ++frame) {
    int w = 0, h = 0;
    window.framebuffer_size(w, h);
    if (w < 1 || h < 1) {
      glfwWaitEvents();
      continue;
    }
    if (!fb || fb->width() != w || fb->height() != h) {
      fb = std::make_unique<Framebuffer>(w, h, 0, GL_RGBA16F);
      s.controls.set_viewport(w, h);
    }
    auto now = std::chrono::steady_clock::now();
    float dt = std::chrono::duration<float>(now - last).count();
    last = now;
    if (s.fly) {
      GLFWwindow* h_ = window.handle();
      auto key = [&](int k) { return glfwGetKey(h_, k) == GLFW_PRESS ? 1.0f : 0.0f; };
      glm::vec3 move(key(GLFW_KEY_D) - key(GLFW_KEY_A), key(GLFW_KEY_E) - key(GLFW_KEY_Q), key(GLFW_KEY_W) - key(GLFW_KEY_S));
      s.controls.fly(move * 0.5f * std::min(dt, 0.1f));
    }
    fb->bind();
    renderer.draw(s.mode, s.controls.camera(), s.background);
    const bool last_frame = frames > 0 && frame + 1 >= frames;
    if (s.screenshot_requested || last_frame) {
      s.screenshot_requested = false;
      save_screenshot(*fb, last_frame ? fs::path(screenshot) : fs::path("realtime_screenshot_" + std::to_string(s.screenshot_count++) + ".png"));
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, w, h);
    glDisable(GL_DEPTH_TEST);
    display.use();
    display.set("u_image", 0);
    display.set("u_exposure", s.exposure);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, fb->color_texture());
    glBindVertexArray(empty_vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    check_gl("showing the frame");
    window.swap_and_poll();
    frame_ms_sum += 1000.0 * dt;
    ++frame_ms_count;
    if (std::chrono::duration<double>(now - title_time).count() > 0.5) {
      std::string title = "realtime view: " + std::string(to_string(s.mode)) + ", " + to_string(s.background) + ", " +
                          std::to_string(int(std::lround(frame_ms_sum / frame_ms_count))) + " ms/frame";
      glfwSetWindowTitle(window.handle(), title.c_str());
      title_time = now;
      frame_ms_sum = 0.0;
      frame_ms_count = 0;
    }
    if (last_frame) break;
  }
  glDeleteVertexArrays(1, &empty_vao);
  return 0;
}

CommandRegistration reg{{"view", "interactive window (GLFW): orbit/pan/zoom/fly, keys switch mode and background",
                         "SCENE.json [--mode local|seed|ibl|ibl-noao|ibl-sampled] [--screenshot FILE.png|.exr --frames N]\n"
                         "  --screenshot F --frames N   draw N frames (default 1), save the last to F and exit\n"
                         "  The keys are printed at start (H prints them again).",
                         {}, run_view}};

}  // namespace
}  // namespace envmap
