#version 330 core
// `ibl`, deferred, second pass: drawn over the mesh's screen rectangle with a depth test that passes
// only where visibility.frag wrote a triangle. The pixel's inputs are rebuilt as the forward pass's
// rasteriser makes them: the pixel centre's ray meets the triangle's plane at barycentric weights
// that are exactly perspective-correct interpolation, so position, normal, uv and AO follow; the
// plane's normal is what cross(dFdx(p), dFdy(p)) points along; and the texture's derivatives are
// the differences along the pixel's own row and column of its 2x2 quad (the "fine" ones, as
// llvmpipe's dFdx takes them: the forward pass hands dFdx(uv) to the footprint filter, whose taps
// move with them). Then ibl.glsl shades it.
#include "brdf.glsl"
#include "ibl.glsl"

uniform usampler2D u_visibility;
uniform samplerBuffer u_triangles;  // per triangle, per corner: (p, ao), (n, u), (v, 0, 0, 0)
uniform mat3 u_pixel_to_ray;        // (window x, window y, 1) -> world direction of that pixel's ray

out vec4 out_color;

// Barycentric weights (of corners 1 and 2) where the ray from the camera along d meets the plane.
vec2 plane_weights(vec3 d, vec3 e1, vec3 e2, vec3 s) {
  vec3 q = cross(d, e2);
  float inv = 1.0 / dot(e1, q);
  return vec2(dot(s, q), dot(d, cross(s, e1))) * inv;
}

void main() {
  int t = int(texelFetch(u_visibility, ivec2(gl_FragCoord.xy), 0).r) - 1;
  vec4 c0 = texelFetch(u_triangles, 9 * t + 0), n0 = texelFetch(u_triangles, 9 * t + 1), w0 = texelFetch(u_triangles, 9 * t + 2);
  vec4 c1 = texelFetch(u_triangles, 9 * t + 3), n1 = texelFetch(u_triangles, 9 * t + 4), w1 = texelFetch(u_triangles, 9 * t + 5);
  vec4 c2 = texelFetch(u_triangles, 9 * t + 6), n2 = texelFetch(u_triangles, 9 * t + 7), w2 = texelFetch(u_triangles, 9 * t + 8);
  vec3 e1 = c1.xyz - c0.xyz, e2 = c2.xyz - c0.xyz, s = u_camera_position - c0.xyz;
  vec2 b = plane_weights(u_pixel_to_ray * vec3(gl_FragCoord.xy, 1.0), e1, e2, s);
  vec3 weights = vec3(1.0 - b.x - b.y, b.x, b.y);
  // An edge-on sliver: the exact ray can meet its plane far outside the triangle the rasteriser
  // covered the pixel with (or not at all); then the weights are pulled into the triangle. Small
  // overshoots at the edges stay as they are: clamping those moved the image further from the
  // forward path's (1.1e-4 against 9e-5 of the brightest value in the textured test).
  if (any(isnan(weights)) || any(isinf(weights))) weights = vec3(1.0 / 3.0);
  if (any(lessThan(weights, vec3(-0.25)))) {
    weights = max(weights, vec3(0.0));
    weights /= weights.x + weights.y + weights.z;
  }
  vec3 p = mat3(c0.xyz, c1.xyz, c2.xyz) * weights;
  vec3 n = mat3(n0.xyz, n1.xyz, n2.xyz) * weights;
  float ao = dot(vec3(c0.w, c1.w, c2.w), weights);
  mat3x2 uvs = mat3x2(vec2(n0.w, w0.x), vec2(n1.w, w1.x), vec2(n2.w, w2.x));
  vec2 uv = uvs * weights;

  // Geometric normal towards the viewer, the shading normal turned to its side (brdf.glsl).
  vec3 v_ray = u_camera_position - p;
  vec3 ng = normalize(cross(e1, e2));
  if (dot(ng, v_ray) < 0.0) ng = -ng;
  n = normalize(n);
  if (dot(n, ng) < 0.0) n = -n;
  n = dot(n, v_ray) > 1e-6 * length(v_ray) ? n : ng;

  vec3 albedo = u_base_color;
  if (u_has_texture) {
    vec2 quad = floor(gl_FragCoord.xy * 0.5) * 2.0 + 0.5;  // the quad's first pixel centre
    vec2 row = vec2(quad.x, gl_FragCoord.y), column = vec2(gl_FragCoord.x, quad.y);
    vec2 bx0 = plane_weights(u_pixel_to_ray * vec3(row, 1.0), e1, e2, s);
    vec2 bx1 = plane_weights(u_pixel_to_ray * vec3(row + vec2(1.0, 0.0), 1.0), e1, e2, s);
    vec2 by0 = plane_weights(u_pixel_to_ray * vec3(column, 1.0), e1, e2, s);
    vec2 by1 = plane_weights(u_pixel_to_ray * vec3(column + vec2(0.0, 1.0), 1.0), e1, e2, s);
    mat2 duv = mat2(uvs[1] - uvs[0], uvs[2] - uvs[0]);  // d uv / d (b1, b2)
    vec2 dx = duv * (bx1 - bx0), dy = duv * (by1 - by0);
    albedo = base_albedo_footprint(uv, dx, dy);
  }
  out_color = vec4(ibl_shade(n, p, normalize(v_ray), albedo, ao), 1.0);
}
