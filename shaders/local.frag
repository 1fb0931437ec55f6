#version 330 core
// `local`: what current simulators do. Blinn-Phong lit by the scene's lights only (inverse-square
// falloff and cones), no environment. Energy-normalised so it is comparable with the path tracer:
//   f = albedo / pi + ks (e + 8) / (8 pi) (n.h)^e,  ks = Fresnel F0 of the coat's IOR,
// e = the scene's Phong exponent (material.seed.phong_exponent).
#include "brdf.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
in float v_ao;

uniform float u_phong_exponent;
uniform float u_f0;

out vec4 out_color;

void main() {
  vec3 n = shading_normal(v_normal, v_position);
  vec3 v = normalize(u_camera_position - v_position);
  vec3 albedo = base_albedo(v_uv);
  float spec_norm = u_f0 * (u_phong_exponent + 8.0) / (8.0 * PI);
  vec3 color = vec3(0.0);
  for (int i = 0; i < LIGHT_COUNT; ++i) {
    vec3 l;
    vec3 e = light_arriving(i, v_position, l);
    float n_dot_l = dot(n, l);
    if (n_dot_l <= 0.0) continue;
    float n_dot_h = max(dot(n, normalize(l + v)), 0.0);
    color += e * n_dot_l * (albedo / PI + spec_norm * pow(n_dot_h, u_phong_exponent));
  }
  out_color = vec4(color, 1.0);
}
