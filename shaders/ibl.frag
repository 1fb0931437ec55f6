#version 330 core
// `ibl`, forward: shades each mesh fragment as it is rasterised (ibl.glsl has the model). The
// renderer uses it where the deferred pass cannot run: a multisampled target, or the window's own.
#include "brdf.glsl"
#include "ibl.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
in float v_ao;

out vec4 out_color;

void main() {
  vec3 n = shading_normal(v_normal, v_position);
  vec3 v = normalize(u_camera_position - v_position);
  out_color = vec4(ibl_shade(n, v_position, v, base_albedo_footprint(v_uv, dFdx(v_uv), dFdy(v_uv)), v_ao), 1.0);
}
