#version 330 core
// Skybox: a unit cube around the camera, built from gl_VertexID (36 vertices, no buffer), in the
// environment's frame and turned into the world by the inverse of u_env_rotation. Each face is drawn
// with its own face image (a layer of u_environment_faces) at its texture coordinates: they are
// affine on the flat face, so perspective-correct interpolation gives each pixel exactly the texel
// position along its own camera ray, as the path tracer's escaping rays look it up, and a 2D lookup
// costs llvmpipe less than a cube lookup (no face selection per pixel).
uniform mat4 u_view_rotation_projection;  // projection * view without translation
uniform mat3 u_env_rotation;               // world direction -> environment frame
out vec2 v_st;
flat out int v_face;

void main() {
  // Two triangles per face; corner bits pick the cube's corners. The faces come as nx px ny py nz pz.
  const int faces[36] = int[36](0, 2, 3, 0, 3, 1,   4, 5, 7, 4, 7, 6,   0, 1, 5, 0, 5, 4,
                                2, 6, 7, 2, 7, 3,   0, 4, 6, 0, 6, 2,   1, 3, 7, 1, 7, 5);
  int c = faces[gl_VertexID];
  vec3 q = vec3((c & 4) != 0 ? 1.0 : -1.0, (c & 2) != 0 ? 1.0 : -1.0, (c & 1) != 0 ? 1.0 : -1.0);
  int face = (gl_VertexID / 6) ^ 1;  // core/cubemap.h order: px nx py ny pz nz
  // core/cubemap.h: px (1,-v,-u) nx (-1,-v,u) py (u,1,v) ny (u,-1,-v) pz (u,-v,1) nz (-u,-v,-1).
  vec2 uv = face == 0 ? vec2(-q.z, -q.y) : face == 1 ? vec2(q.z, -q.y) : face == 2 ? vec2(q.x, q.z)
          : face == 3 ? vec2(q.x, -q.z) : face == 4 ? vec2(q.x, -q.y) : vec2(-q.x, -q.y);
  v_st = 0.5 * uv + 0.5;
  v_face = face;
  gl_Position = u_view_rotation_projection * vec4(transpose(u_env_rotation) * q, 1.0);
}
