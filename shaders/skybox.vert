#version 330 core
// Skybox: a unit cube around the camera, built from gl_VertexID (36 vertices, no buffer). The
// direction interpolated across a flat face is exact per pixel, so each pixel sees the environment
// along its own camera ray, as the path tracer's escaping rays do.
uniform mat4 u_view_rotation_projection;  // projection * view without translation
out vec3 v_direction;

void main() {
  // Two triangles per face; corner bits pick the cube's corners.
  const int faces[36] = int[36](0, 2, 3, 0, 3, 1,   4, 5, 7, 4, 7, 6,   0, 1, 5, 0, 5, 4,
                                2, 6, 7, 2, 7, 3,   0, 4, 6, 0, 6, 2,   1, 3, 7, 1, 7, 5);
  int c = faces[gl_VertexID];
  vec3 p = vec3((c & 4) != 0 ? 1.0 : -1.0, (c & 2) != 0 ? 1.0 : -1.0, (c & 1) != 0 ? 1.0 : -1.0);
  v_direction = p;
  gl_Position = u_view_rotation_projection * vec4(p, 1.0);
}
