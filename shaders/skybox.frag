#version 330 core
// The skybox background: environment radiance from the face image the fragment's face shows
// (intensity already in the texels). Bilinear within the face, clamped at its edges, as core's
// CubeMap::sample (the reference's lookup) does. Alpha 0 marks "no surface".
in vec2 v_st;
flat in int v_face;
uniform sampler2DArray u_environment_faces;
out vec4 out_color;

void main() { out_color = vec4(texture(u_environment_faces, vec3(v_st, float(v_face))).rgb, 0.0); }
