#version 330 core
// `ibl`, deferred, second pass: drawn over the mesh's screen rectangle with a depth test that passes
// only where gbuffer.frag wrote the mesh; shades that pixel from its G-buffer texels (ibl.glsl).
// The point is p = camera + distance * (the pixel centre's ray), where the forward pass's
// interpolated position lies too.
#include "brdf.glsl"
#include "ibl.glsl"

uniform sampler2D u_gbuffer_normal_ao;
uniform sampler2D u_gbuffer_albedo_distance;
uniform mat3 u_pixel_to_ray;   // (window x, window y, 1) -> world direction of that pixel's ray

out vec4 out_color;

void main() {
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 g0 = texelFetch(u_gbuffer_normal_ao, px, 0);
  vec4 g1 = texelFetch(u_gbuffer_albedo_distance, px, 0);
  vec3 d = normalize(u_pixel_to_ray * vec3(gl_FragCoord.xy, 1.0));
  out_color = vec4(ibl_shade(g0.xyz, u_camera_position + g1.w * d, -d, g1.rgb, g0.w), 1.0);
}
