#version 330 core
// The one vertex stage of the three mesh modes (local, seed, ibl): they differ only in shading. The
// mesh arrives in world space (the scene transform is applied once on the CPU, as in rt-reference).
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in float a_ao;

uniform mat4 u_view_projection;

out vec3 v_position;
out vec3 v_normal;
out vec2 v_uv;
out float v_ao;

void main() {
  v_position = a_position;
  v_normal = a_normal;
  v_uv = a_uv;
  v_ao = a_ao;
  gl_Position = u_view_projection * vec4(a_position, 1.0);
}
