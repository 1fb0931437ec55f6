#version 330 core
// `seed`: the thesis's Appendix A fragment shader, kept as it was:
//   c = environment cube map at the reflection vector, o = base texture, co = c + o
//   colour = ambient * co + diffuse * co * max(n.l, 0) + specular * co * (n.h)^exponent (only on
//   faces turned to the light), with the thesis's weights 0.2 / 0.4 / 0.4 and exponent 80 taken
//   from material.seed.
// The thesis's ambient colour is white. Its specular colour reads (0, 0, 1), which is clearly a typo
// (a blue highlight on tissue): we use white instead.
// Like the thesis's shader, the light only gives a direction (one light: the scene's first), with
// no intensity or falloff; the environment is looked up with the scene's intensity and rotation
// (and its proxy sphere, when the scene has one: not in the thesis).
#include "brdf.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
in float v_ao;

uniform samplerCube u_environment;
uniform float u_seed_ambient;
uniform float u_seed_diffuse;
uniform float u_seed_specular;
uniform float u_seed_exponent;

out vec4 out_color;

void main() {
  vec3 n = shading_normal(v_normal, v_position);
  vec3 v = normalize(u_camera_position - v_position);
  vec3 c = texture(u_environment, env_lookup(v_position, reflect(-v, n))).rgb;
  vec3 o = base_albedo(v_uv);
  vec3 co = c + o;
  const vec3 ambient_colour = vec3(1.0), specular_colour = vec3(1.0);  // thesis: (0, 0, 1), a typo
  vec3 color = u_seed_ambient * ambient_colour * co;
  if (u_light_count > 0) {
    vec3 l = normalize(u_light_position[0] - v_position);
    float n_dot_l = dot(n, l);
    color += u_seed_diffuse * co * max(n_dot_l, 0.0);
    if (n_dot_l > 0.0) {
      float n_dot_h = max(dot(n, normalize(l + v)), 0.0);
      color += u_seed_specular * specular_colour * co * pow(n_dot_h, u_seed_exponent);
    }
  }
  out_color = vec4(color, 1.0);
}
