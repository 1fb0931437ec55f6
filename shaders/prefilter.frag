#version 330 core
// One level of the GGX-prefiltered environment (core/ibl_bake.h prefilter_ggx, the same estimator):
// the viewport is the level's six faces stacked, face f in rows [f n, (f + 1) n), texel row 0 of a
// face at the bottom of its band (its t = 0, as the faces are uploaded). Each texel sums the
// precomputed GGX samples (u_samples: direction l in the texel's frame, and the source lod) read
// trilinearly from the source's box mip chain, weighted by l.z.
uniform samplerCube u_source;    // box mip chain, full float; seamless filtering off, as on the CPU
uniform samplerBuffer u_samples;  // RGBA32F: (l.x, l.y, l.z, lod)
uniform int u_sample_count;
uniform int u_size;               // the level's face size
uniform float u_inv_total;        // 1 / sum of l.z
out vec4 o_color;

// core/cubemap.h cube_direction.
vec3 cube_direction(int face, float u, float v) {
  if (face == 0) return vec3(1.0, -v, -u);
  if (face == 1) return vec3(-1.0, -v, u);
  if (face == 2) return vec3(u, 1.0, v);
  if (face == 3) return vec3(u, -1.0, -v);
  if (face == 4) return vec3(u, -v, 1.0);
  return vec3(-u, -v, -1.0);
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  int face = p.y / u_size, y = p.y - face * u_size;
  float u = 2.0 * (float(p.x) + 0.5) / float(u_size) - 1.0, v = 2.0 * (float(y) + 0.5) / float(u_size) - 1.0;
  vec3 n = normalize(cube_direction(face, u, v));
  // core/ibl_bake.cpp frame() (Duff et al. 2017); copysign(1, n.z), so n.z = 0 takes +1.
  float s = n.z < 0.0 ? -1.0 : 1.0;
  float a = -1.0 / (s + n.z), c = n.x * n.y * a;
  vec3 t = vec3(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
  vec3 b = vec3(c, s + n.y * n.y * a, -n.y);
  vec3 sum = vec3(0.0);
  for (int k = 0; k < u_sample_count; ++k) {
    vec4 q = texelFetch(u_samples, k);
    sum += textureLod(u_source, t * q.x + b * q.y + n * q.z, q.w).rgb * q.z;
  }
  o_color = vec4(sum * u_inv_total, 1.0);
}
