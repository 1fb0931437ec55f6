#version 330 core
// Skydome: a tessellated unit sphere around the camera (a vertex buffer from the renderer). Each
// fragment interpolates a point on a flat triangle, whose direction from the centre is exact.
layout(location = 0) in vec3 a_position;
uniform mat4 u_view_rotation_projection;  // projection * view without translation
out vec3 v_direction;

void main() {
  v_direction = a_position;
  gl_Position = u_view_rotation_projection * vec4(a_position, 1.0);
}
