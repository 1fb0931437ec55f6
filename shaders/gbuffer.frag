#version 330 core
// `ibl`, deferred, first pass: the mesh's surface inputs per pixel, for ibl_deferred.frag. The
// mesh's triangles cover ~10 pixels each on the demo view, and llvmpipe shades whole 4x4 blocks, so
// most of a triangle's shader lanes run for uncovered pixels: this pass keeps that waste cheap, and
// the shading proper then runs once per covered pixel in full blocks.
#include "brdf.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec2 v_uv;
in float v_ao;

layout(location = 0) out vec4 g_normal_ao;         // shading normal, AO
layout(location = 1) out vec4 g_albedo_distance;   // base albedo, distance from the camera

void main() {
  g_normal_ao = vec4(shading_normal(v_normal, v_position), v_ao);
  g_albedo_distance = vec4(base_albedo(v_uv), length(v_position - u_camera_position));
}
