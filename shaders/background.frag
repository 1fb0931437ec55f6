#version 330 core
// The skydome background: environment radiance along the pixel's ray
// (intensity already in the texels, rotation applied here). Alpha 0 marks "no surface".
#include "brdf.glsl"

in vec3 v_direction;
uniform samplerCube u_environment;
out vec4 out_color;

void main() { out_color = vec4(texture(u_environment, env_lookup(u_camera_position, normalize(v_direction))).rgb, 0.0); }
