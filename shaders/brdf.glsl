// Shared GLSL for every mode: the wet-tissue BRDF of core/brdf.h (same formulas, checked against the
// C++ by realtime's brdf test), SH9 irradiance, the scene's lights and the environment lookup.
// GLSL 3.30 so that the 3.3 core fallback compiles the same text.

const float PI = 3.14159265358979323846;

// Exact unpolarised dielectric Fresnel, light arriving from n = 1 into index eta (brdf.h).
float fresnel_dielectric(float cos_i, float eta) {
  cos_i = clamp(cos_i, 0.0, 1.0);
  float sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
  if (sin2_t >= 1.0) return 1.0;
  float cos_t = sqrt(1.0 - sin2_t);
  // rs = a / b, rp = c / d, summed over one denominator: one division instead of two (llvmpipe
  // divides at full precision, and this runs three times per light per pixel).
  float a = cos_i - eta * cos_t, b = cos_i + eta * cos_t;
  float c = eta * cos_i - cos_t, d = eta * cos_i + cos_t;
  float bd = b * d;
  return 0.5 * (a * a * d * d + c * c * b * b) / (bd * bd);
}

float ggx_d(float n_dot_h, float alpha) {
  float a2 = alpha * alpha;
  float d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
  return a2 / (PI * d * d);
}

float ggx_lambda(float cos_theta, float alpha) {
  float c2 = cos_theta * cos_theta;
  if (c2 <= 0.0) return 1e30;
  float t2 = (1.0 - c2) / c2;
  return 0.5 * (sqrt(1.0 + alpha * alpha * t2) - 1.0);
}

// Height-correlated Smith masking-shadowing.
float ggx_g2(float n_dot_l, float n_dot_v, float alpha) {
  return 1.0 / (1.0 + ggx_lambda(n_dot_l, alpha) + ggx_lambda(n_dot_v, alpha));
}

// The light-independent part of f(l, v) at one pixel, computed once for all its lights.
struct ViewTerms {
  float n_dot_v;       // > 0 where f is evaluated (f is zero below the horizon)
  float smith_v;       // S(n.v), see tissue_brdf_v
  float transmission;  // 1 - F(n.v), the view side of the coat's diffuse transmission
};

ViewTerms view_terms(float n_dot_v, float alpha, float view_transmission) {
  float a2 = alpha * alpha;
  return ViewTerms(n_dot_v, sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2), view_transmission);
}

// f(l, v) of core/brdf.h: GGX coat plus the diffuse base seen through the coat twice. Zero below
// the horizon on either side. alpha is already roughness_to_alpha(roughness). The coat term
// D G2 F(v.h) / (4 n.l n.v) is written with Smith's height-correlated G2 = 1 / (1 + L(n.l) + L(n.v))
// in its visibility form: with S(c) = sqrt(c^2 (1 - a^2) + a^2), L(c) = (S(c) / c - 1) / 2 and so
//   G2 / (4 n.l n.v) = 1 / (2 (n.v S(n.l) + n.l S(n.v))),
// the same function; with D folded in, one division and one square root per light instead of
// five divisions and two square roots.
vec3 tissue_brdf_v(vec3 n, vec3 l, vec3 v, ViewTerms view, vec3 albedo, float alpha, float eta) {
  float n_dot_l = dot(n, l);
  if (n_dot_l <= 0.0 || view.n_dot_v <= 0.0) return vec3(0.0);
  vec3 h = normalize(l + v);
  float a2 = alpha * alpha;
  float n_dot_h = dot(n, h);
  float d = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;  // D = a^2 / (pi d^2)
  float smith_l = sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2);
  float spec = a2 * fresnel_dielectric(dot(v, h), eta) /
               (2.0 * PI * d * d * (view.n_dot_v * smith_l + n_dot_l * view.smith_v));
  float transmission = (1.0 - fresnel_dielectric(n_dot_l, eta)) * view.transmission;
  return vec3(spec) + transmission * albedo * (1.0 / PI);
}

// tissue_brdf_v for light arriving from the viewer (the scope light, at the camera): l = v, so
// h = v, F(v.h) = F(1) = f0 = ((eta - 1) / (eta + 1))^2, 1 - F(n.l) is the view's own transmission and
// S(n.l) = S(n.v): no half vector, no Fresnel, no square root of its own.
vec3 tissue_brdf_from_viewer(ViewTerms view, vec3 albedo, float alpha, float f0) {
  if (view.n_dot_v <= 0.0) return vec3(0.0);
  float a2 = alpha * alpha;
  float d = view.n_dot_v * view.n_dot_v * (a2 - 1.0) + 1.0;
  float spec = a2 * f0 / (4.0 * PI * d * d * view.n_dot_v * view.smith_v);
  return vec3(spec) + (view.transmission * view.transmission) * albedo * (1.0 / PI);
}

vec3 tissue_brdf(vec3 n, vec3 l, vec3 v, vec3 albedo, float alpha, float eta) {
  float n_dot_v = dot(n, v);
  return tissue_brdf_v(n, l, v, view_terms(n_dot_v, alpha, 1.0 - fresnel_dielectric(n_dot_v, eta)), albedo, alpha, eta);
}

// Irradiance from the `bake ibl` coefficients: E(n) = sum_i u_sh9[i] p_i(n), with
// p = [1, y, z, x, xy, yz, 3z^2 - 1, xz, x^2 - y^2] and n in the environment frame.
uniform vec3 u_sh9[9];
vec3 sh9_irradiance(vec3 n) {
  return u_sh9[0] + u_sh9[1] * n.y + u_sh9[2] * n.z + u_sh9[3] * n.x + u_sh9[4] * (n.x * n.y) + u_sh9[5] * (n.y * n.z) +
         u_sh9[6] * (3.0 * n.z * n.z - 1.0) + u_sh9[7] * (n.x * n.z) + u_sh9[8] * (n.x * n.x - n.y * n.y);
}

// The scene's point, spot and scope lights (world space). cos_outer < -1.5 means no cone. The
// mesh modes loop over LIGHT_COUNT, the scene's light count, which the renderer defines when it
// compiles them: a constant trip count is unrolled, so the arrays are read at constant indices
// (llvmpipe reads a uniform array at a run-time index lane by lane).
const int MAX_LIGHTS = 8;
uniform int u_light_count;
uniform vec3 u_light_position[MAX_LIGHTS];
uniform vec3 u_light_direction[MAX_LIGHTS];
uniform vec3 u_light_intensity[MAX_LIGHTS];
uniform float u_light_cos_inner[MAX_LIGHTS];
uniform float u_light_cos_outer[MAX_LIGHTS];

// core cone_falloff: 1 inside the inner cone, 0 outside the outer one, smoothstep between.
float cone_falloff(int i, float cos_angle) {
  float co = u_light_cos_outer[i], ci = u_light_cos_inner[i];
  if (co < -1.5) return 1.0;
  if (cos_angle <= co) return 0.0;
  if (cos_angle >= ci) return 1.0;
  float t = (cos_angle - co) / (ci - co);
  return t * t * (3.0 - 2.0 * t);
}

// Irradiance-at-normal-incidence of light i at p (intensity * cone / d^2) and the unit direction to it.
vec3 light_arriving(int i, vec3 p, out vec3 l) {
  vec3 d = u_light_position[i] - p;
  float dist2 = max(dot(d, d), 1e-12);
  l = d * inversesqrt(dist2);
  return u_light_intensity[i] * (cone_falloff(i, dot(u_light_direction[i], -l)) / dist2);
}

// World direction -> environment frame (undoes rotation_deg and the orientation, core
// environment_lookup_direction).
uniform mat3 u_env_rotation;
// The environment's proxy sphere (scene.json environment.proxy; radius 0: at infinity).
uniform vec3 u_env_proxy_center;
uniform vec3 u_env_proxy_capture;  // where the map was seen from
uniform float u_env_proxy_radius;
// The proxy's distance cube (environment.proxy.distance), in the map's frame: the distance from the
// capture point per map direction. Off: the sphere.
uniform bool u_env_proxy_has_distance;
uniform samplerCube u_env_proxy_distance;
const int PROXY_DISTANCE_STEPS = 6;  // core kProxyDistanceSteps

float proxy_distance(vec3 world_dir) { return textureLod(u_env_proxy_distance, u_env_rotation * world_dir, 0.0).r; }

// Where the ray from p along d leaves the sphere of radius r about the capture point, as t.
float capture_sphere_exit(vec3 p, vec3 d, float r) {
  vec3 o = p - u_env_proxy_capture;
  float b = dot(o, d), disc = b * b - (dot(o, o) - r * r);
  return disc >= 0.0 ? sqrt(disc) - b : -1.0;
}

float proxy_gap(vec3 p, vec3 d, float t) {
  vec3 q = p + t * d - u_env_proxy_capture;
  float len = length(q);
  return len > 0.0 ? len - proxy_distance(q / len) : -proxy_distance(d);
}

// The direction from the capture point to where the ray meets the distance cube's surface: core
// distance_proxy_point's steps (two fixed-point, then secant, PROXY_DISTANCE_STEPS in all).
vec3 distance_proxy_direction(vec3 p, vec3 d) {
  vec3 o = p - u_env_proxy_center;  // the bounding sphere caps every step, as in core
  float bb = dot(o, d), disc = bb * bb - (dot(o, o) - u_env_proxy_radius * u_env_proxy_radius);
  float t_max = disc >= 0.0 ? sqrt(disc) - bb : -1.0;
  if (t_max <= 0.0) return d;  // the ray misses the bound: as the sphere, its own direction
  float t0 = capture_sphere_exit(p, d, proxy_distance(d));
  if (t0 <= 0.0) return d;
  t0 = min(t0, t_max);
  float t1 = capture_sphere_exit(p, d, proxy_distance(normalize(p + t0 * d - u_env_proxy_capture)));
  if (t1 <= 0.0) t1 = t0;
  t1 = min(t1, t_max);
  float g0 = proxy_gap(p, d, t0), g1 = proxy_gap(p, d, t1);
  for (int k = 2; k < PROXY_DISTANCE_STEPS; ++k) {
    if (g1 == g0 || abs(g1) <= 1e-7) break;
    float t2 = clamp(t1 - g1 * (t1 - t0) / (g1 - g0), 0.0, t_max);
    t0 = t1;
    g0 = g1;
    t1 = t2;
    g1 = proxy_gap(p, d, t1);
  }
  vec3 q = p + t1 * d - u_env_proxy_capture;
  return length(q) > 0.0 ? q : d;
}

// The environment-frame direction to look the map up by, for a ray from p along unit d: with a
// proxy, the direction from its capture point to where the ray leaves it (a local reflection
// probe's parallax correction, core proxy_direction), or meets the distance cube's surface,
// else d; then the map's rotation.
vec3 env_lookup(vec3 p, vec3 d) {
  if (u_env_proxy_radius > 0.0 && u_env_proxy_has_distance) {
    d = distance_proxy_direction(p, d);
  } else if (u_env_proxy_radius > 0.0) {
    vec3 o = p - u_env_proxy_center;
    float b = dot(o, d), disc = b * b - (dot(o, o) - u_env_proxy_radius * u_env_proxy_radius);
    if (disc >= 0.0 && sqrt(disc) > b) d = p + (sqrt(disc) - b) * d - u_env_proxy_capture;  // the far root t > 0
  }
  return u_env_rotation * normalize(d);  // unit: the SH9 polynomial needs it (cube lookups do not)
}

// The material's surface inputs, shared by the mesh modes.
uniform vec3 u_camera_position;
uniform sampler2D u_base_texture;
uniform bool u_has_texture;
uniform vec3 u_base_color;

// OBJ texture coordinates have v = 0 at the bottom; our images have row 0 (t = 0) at the top. The
// texture repeats, like rt-reference's lookup.
vec3 base_albedo(vec2 uv) {
  return u_has_texture ? texture(u_base_texture, vec2(uv.x, 1.0 - uv.y)).rgb : u_base_color;
}

// The base texture over the pixel's footprint, given uv's screen derivatives: ANISO_TAPS trilinear
// taps spread along the footprint's long axis over its excess length, each filtered for the short
// axis (and for its share of the long one). A single trilinear tap picks its mip from the long
// axis and blurs grazing views (the ibl modes, default scene, against the path tracer, which
// averages the footprint: FLIP 0.0387 -> 0.0360, RMSE 0.0075 -> 0.0063 with 4 taps). The spread and
// the taps' filters are continuous in the derivatives, so that the deferred pass, whose derivatives
// differ from the rasteriser's by rounding, gives the same image. OpenGL's own anisotropic filtering
// does as well on a GPU, but llvmpipe's takes 15x the frame time.
const int ANISO_TAPS = 4;
vec3 base_albedo_footprint(vec2 uv, vec2 dx, vec2 dy) {
  if (!u_has_texture) return u_base_color;
  vec2 t = vec2(uv.x, 1.0 - uv.y);  // rows run top-down in the texture
  dx.y = -dx.y;
  dy.y = -dy.y;
  bool x_longer = dot(dx, dx) >= dot(dy, dy);
  vec2 major = x_longer ? dx : dy, minor = x_longer ? dy : dx;
  float long_len = length(major), short_len = length(minor);
  if (long_len <= 0.0) return textureGrad(u_base_texture, t, dx, dy).rgb;
  vec2 axis = major / long_len;
  vec2 spread = axis * (long_len - short_len);
  vec2 tap_major = axis * max(short_len, long_len / float(ANISO_TAPS));
  vec3 sum = vec3(0.0);
  for (int i = 0; i < ANISO_TAPS; ++i)
    sum += textureGrad(u_base_texture, t + spread * ((float(i) + 0.5) / float(ANISO_TAPS) - 0.5), tap_major, minor).rgb;
  return sum * (1.0 / float(ANISO_TAPS));
}

// Interpolated normal, turned to the viewer's side of the triangle, as rt-reference does it: the side
// comes from the triangle's own plane (screen derivatives of the position), not from its winding;
// a shading normal that still faces away from the viewer gives way to the geometric one.
vec3 shading_normal(vec3 n, vec3 p) {
  vec3 v = u_camera_position - p;
  vec3 ng = normalize(cross(dFdx(p), dFdy(p)));
  if (dot(ng, v) < 0.0) ng = -ng;
  n = normalize(n);
  if (dot(n, ng) < 0.0) n = -n;
  return dot(n, v) > 1e-6 * length(v) ? n : ng;
}
