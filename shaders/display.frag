#version 330 core
// `realtime view` only: shows the linear float frame on an 8-bit window, exposure then the sRGB
// curve (the same encoding core write_image uses for PNG). Screenshots read the float frame itself.
uniform sampler2D u_image;
uniform float u_exposure;
out vec4 out_color;

vec3 srgb_encode(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() { out_color = vec4(srgb_encode(texelFetch(u_image, ivec2(gl_FragCoord.xy), 0).rgb * u_exposure), 1.0); }
