#version 330 core
// Test pass (realtime brdf test): evaluates brdf.glsl at the inputs stored per pixel so the C++ side
// can compare with core/brdf.h. Input texel: (cos theta_l, cos theta_v, phi between l and v, alpha).
// u_output 0: (F(cos_l), D(n.h), G2(n.l, n.v), cone falloff of light 0 at cos_l); 1: tissue_brdf;
// 2: SH9 irradiance at l with u_sh9; 3: tissue_brdf_from_viewer at cos_v (l = v).
#include "brdf.glsl"

uniform sampler2D u_inputs;
uniform int u_output;
uniform float u_eta;
out vec4 out_color;

void main() {
  vec4 in_ = texelFetch(u_inputs, ivec2(gl_FragCoord.xy), 0);
  float cl = in_.x, cv = in_.y, phi = in_.z, alpha = in_.w;
  vec3 n = vec3(0.0, 0.0, 1.0);
  vec3 l = vec3(sqrt(max(1.0 - cl * cl, 0.0)), 0.0, cl);
  vec3 v = vec3(sqrt(max(1.0 - cv * cv, 0.0)) * cos(phi), sqrt(max(1.0 - cv * cv, 0.0)) * sin(phi), cv);
  if (u_output == 0) {
    vec3 h = normalize(l + v);
    out_color = vec4(fresnel_dielectric(cl, u_eta), ggx_d(h.z, alpha), ggx_g2(cl, cv, alpha), cone_falloff(0, cl));
  } else if (u_output == 1) {
    out_color = vec4(tissue_brdf(n, l, v, vec3(0.9, 0.5, 0.1), alpha, u_eta), 1.0);
  } else if (u_output == 2) {
    out_color = vec4(sh9_irradiance(l), 1.0);
  } else {
    float f = fresnel_dielectric(cv, u_eta);
    float r = (u_eta - 1.0) / (u_eta + 1.0);
    out_color = vec4(tissue_brdf_from_viewer(view_terms(cv, alpha, 1.0 - f), vec3(0.9, 0.5, 0.1), alpha, r * r), 1.0);
  }
}
