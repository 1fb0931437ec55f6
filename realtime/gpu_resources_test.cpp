// Shader loading and the GLSL BRDF: the include file evaluates the same numbers as core/brdf.h, and
// a shader that does not compile is an error naming its file and line.
#include <gtest/gtest.h>

#include <cstdlib>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <fstream>

#include "error.h"
#include "gl_context.h"
#include "gpu_resources.h"
#include "scene.h"
#include "test_scene.h"

namespace envmap {
namespace {

using namespace rt_test;

// Runs brdf_check.frag over a texture of inputs (cos_l, cos_v, phi, alpha) and returns RGBA.
Image evaluate_glsl(const Image& inputs, int output, float eta, const std::vector<glm::vec3>& sh9 = std::vector<glm::vec3>(9)) {
  Program p("fullscreen.vert", "brdf_check.frag");
  Texture in = Texture::from_image(inputs, false, true);
  Framebuffer fb(inputs.width, inputs.height);
  p.use();
  p.set("u_inputs", 0);
  in.bind(0);
  p.set("u_output", output);
  p.set("u_eta", eta);
  p.set("u_sh9", sh9);
  // Light 0: a 40-degree cone with a 25-degree inner cone, for cone_falloff.
  p.set("u_light_cos_inner[0]", std::cos(glm::radians(25.0f)));
  p.set("u_light_cos_outer[0]", std::cos(glm::radians(40.0f)));
  GLuint vao;
  glGenVertexArrays(1, &vao);
  glBindVertexArray(vao);
  glDisable(GL_DEPTH_TEST);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glDeleteVertexArrays(1, &vao);
  check_gl("brdf check pass");
  return fb.read_rgba();
}

// 16 x 16 inputs spanning grazing to normal angles, azimuths and roughness down to the clamp.
Image brdf_inputs() {
  Image in(16, 16, 4);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) {
      float cl = std::min(1.0f, 0.02f + 0.98f * x / 15.0f), cv = std::min(1.0f, 0.03f + 0.97f * ((x * 7 + y * 3) % 16) / 15.0f);
      float phi = kPi * y / 15.0f, alpha = std::max(1e-3f, std::pow(y / 15.0f, 1.5f));
      in.at(x, y, 0) = cl;
      in.at(x, y, 1) = cv;
      in.at(x, y, 2) = phi;
      in.at(x, y, 3) = alpha;
    }
  return in;
}

void expect_close(float gpu, float cpu, const std::string& what) {
  EXPECT_NEAR(gpu, cpu, 1e-5f + 2e-4f * std::abs(cpu)) << what;
}

TEST(GlslBrdf, AgreesWithCoreBrdf) {
  HeadlessContext context;
  const Image in = brdf_inputs();
  LightDesc cone;
  cone.type = LightType::kSpot;
  cone.inner_deg = 25.0f;
  cone.outer_deg = 40.0f;
  int viewer_checked = 0;
  for (float eta : {1.0f, 1.38f, 1.7f}) {
    Image terms = evaluate_glsl(in, 0, eta), full = evaluate_glsl(in, 1, eta), from_viewer = evaluate_glsl(in, 3, eta);
    // The image comes back with row 0 at the top, which is GL row 15: flip to index the inputs.
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        const int gy = 15 - y;
        float cl = in.at(x, gy, 0), cv = in.at(x, gy, 1), phi = in.at(x, gy, 2), alpha = in.at(x, gy, 3);
        float sl = std::sqrt(std::max(1 - cl * cl, 0.0f)), sv = std::sqrt(std::max(1 - cv * cv, 0.0f));
        glm::vec3 l(sl, 0, cl), v(sv * std::cos(phi), sv * std::sin(phi), cv);
        glm::vec3 h = glm::normalize(l + v);
        std::string at = "eta " + std::to_string(eta) + " cl " + std::to_string(cl) + " cv " + std::to_string(cv) + " alpha " + std::to_string(alpha);
        expect_close(terms.at(x, y, 0), fresnel_dielectric(cl, eta), "F " + at);
        expect_close(terms.at(x, y, 1), ggx_d(h.z, alpha), "D " + at);
        expect_close(terms.at(x, y, 2), ggx_g2(cl, cv, alpha), "G2 " + at);
        expect_close(terms.at(x, y, 3), cone_falloff(cone, cl), "cone " + at);
        // The full BRDF: brdf.h's coat term plus its weighted base albedo.
        glm::vec3 albedo(0.9f, 0.5f, 0.1f);
        float spec = coat_specular(cl, cv, h.z, glm::dot(v, h), alpha, eta);
        float base = base_diffuse_weight(cl, cv, eta);
        for (int k = 0; k < 3; ++k) expect_close(full.at(x, y, k), spec + base * albedo[k], "f " + at);
        // The same BRDF with the light at the viewer (l = v), in its shortened form. Near the
        // mirror peak of a sharp lobe, d = c^2 (a^2 - 1) + 1 is a difference of numbers near 1: its
        // float rounding (about 1.2e-7, in both implementations) moves f = ... / d^2 by more than
        // the tolerance once d < 2.4e-3 (at c = 1, a = 1e-3 by 3%), a comparison of roundings.
        const double d = double(cv) * cv * (double(alpha) * alpha - 1.0) + 1.0;
        if (d < 2.4e-3) continue;
        ++viewer_checked;
        const float spec_v = coat_specular(cv, cv, cv, 1.0f, alpha, eta), base_v = base_diffuse_weight(cv, cv, eta);
        for (int k = 0; k < 3; ++k) expect_close(from_viewer.at(x, y, k), spec_v + base_v * albedo[k], "f(v, v) " + at);
      }
  }
  EXPECT_GT(viewer_checked, 3 * 256 * 9 / 10) << "the l = v form was checked at too few inputs";
}

TEST(GlslBrdf, Sh9MatchesTheContractPolynomial) {
  HeadlessContext context;
  std::vector<glm::vec3> sh(9);
  for (int i = 0; i < 9; ++i) sh[i] = glm::vec3(0.1f * (i + 1), -0.05f * i, i == 0 ? 3.0f : 0.02f * i);
  const Image in = brdf_inputs();
  Image e = evaluate_glsl(in, 2, 1.38f, sh);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) {
      float cl = in.at(x, 15 - y, 0);
      glm::vec3 n(std::sqrt(std::max(1 - cl * cl, 0.0f)), 0, cl);
      float p[9] = {1, n.y, n.z, n.x, n.x * n.y, n.y * n.z, 3 * n.z * n.z - 1, n.x * n.z, n.x * n.x - n.y * n.y};
      glm::vec3 expect(0.0f);
      for (int i = 0; i < 9; ++i) expect += sh[i] * p[i];
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(e.at(x, y, k), expect[k], 1e-5f);
    }
}

TEST(Shaders, IncludesAreExpandedWithLineMapping) {
  std::vector<std::string> names;
  std::string text = expand_includes("ibl.frag", names);
  ASSERT_EQ(names.size(), 3u);
  EXPECT_NE(names[1].find("brdf.glsl"), std::string::npos);
  EXPECT_NE(names[2].find("ibl.glsl"), std::string::npos);
  EXPECT_EQ(text.find("#include"), std::string::npos);
  EXPECT_NE(text.find("float ggx_d("), std::string::npos);
  EXPECT_EQ(text.rfind("#version", 0), 0u) << "the #version line must stay first";
  EXPECT_EQ(map_info_log("0:12(5): error: x\n1:3(1): error: y\n", names),
            names[0] + ":12(5): error: x; " + names[1] + ":3(1): error: y");
}

// A copy of shaders/ with one line broken: the error names the file and the line.
TEST(Shaders, CompileErrorNamesFileAndLine) {
  fs::path dir = fresh_dir("broken_shaders");
  for (const auto& e : fs::directory_iterator(fs::path(ENVMAP_SOURCE_DIR) / "shaders")) fs::copy(e.path(), dir / e.path().filename());
  // Line 7 of brdf.glsl becomes a syntax error; it is reached through seed.frag's #include.
  std::string text = slurp(dir / "brdf.glsl");
  size_t pos = 0;
  for (int i = 0; i < 6; ++i) pos = text.find('\n', pos) + 1;
  text.insert(pos, "this is not GLSL;\n");
  write_text(dir / "brdf.glsl", text);
  setenv("ENVMAP_SHADER_DIR", dir.c_str(), 1);
  HeadlessContext context;
  try {
    Program p("mesh.vert", "seed.frag");
    FAIL() << "a broken shader must not compile";
  } catch (const Error& e) {
    std::string msg = e.what();
    EXPECT_NE(msg.find((dir / "brdf.glsl").string() + ":7"), std::string::npos) << msg;
    EXPECT_NE(msg.find("GLSL compile failed"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
  }
  unsetenv("ENVMAP_SHADER_DIR");
  EXPECT_NO_THROW(Program("mesh.vert", "seed.frag"));  // the embedded copy is intact
}

}  // namespace
}  // namespace envmap
