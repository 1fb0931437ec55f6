// The `ibl` shading of one surface point, physically based, the material of core/brdf.h (GGX coat
// over a diffuse base). Shared by the forward pass (ibl.frag) and the deferred one (ibl_deferred.frag).
//  - environment diffuse: SH9 irradiance E(n) * albedo / pi * (1 - F(n.v)) * T (E looked up through
//    the environment's proxy sphere when it has one, as the reflection is), where T is the
//    coat's hemispherical diffuse transmission (brdf.h coat_diffuse_transmission) standing in for
//    the (1 - F(n.l)) factor averaged over the incoming light (u_sh9 is already times the
//    environment intensity);
//  - environment specular: split sum, prefiltered mip at lod sqrt(alpha) (L - 1) times the coat's
//    specular albedo E(n.v) with brdf.h's exact Fresnel (core's coat_specular_albedo, a table per
//    material: an IOR of 1, no coat, reflects nothing). The DFG table's Schlick split (F0 R + F90 G)
//    is exact only at normal incidence: against the reference in a constant environment it left
//    the coat's reflection 11% dark over most of the liver and 7-10% bright at grazing views;
//  - point, spot and scope lights: the full brdf.h BRDF with exact Fresnel, evaluated analytically
//    (for the scope light, at the camera, in its l = v form);
//  - ibl-sampled (u_lobe_samples > 0): the prefiltered lookup replaced by the lobe itself, sampled
//    (lobe_radiance below);
//  - optional multiscatter energy compensation of the environment's specular term (u_multiscatter);
//  - per-vertex ambient occlusion multiplies the environment terms only (u_use_ao false: ibl-noao).
// Needs brdf.glsl first, and LIGHT_COUNT, CAMERA_LIGHTS and COAT_ALBEDO_SIZE defined (the renderer's
// shader_defines).

#ifndef CAMERA_LIGHTS
#error "ibl.glsl needs CAMERA_LIGHTS (bit i: light i is at the camera), defined with LIGHT_COUNT"
#endif
#ifndef COAT_ALBEDO_SIZE
#error "ibl.glsl needs COAT_ALBEDO_SIZE (the entries of u_coat_albedo)"
#endif

uniform samplerCube u_prefiltered;
uniform sampler2D u_dfg;
uniform float u_prefiltered_lod;   // sqrt(alpha) (L - 1): the level of the material's alpha
uniform float u_dfg_v;             // sqrt(alpha), the DFG table's second coordinate
uniform float u_env_intensity;
uniform float u_alpha;
uniform float u_eta;
uniform float u_f0;
uniform float u_coat_albedo[COAT_ALBEDO_SIZE];  // E(n.v) at n.v = (i + 0.5) / COAT_ALBEDO_SIZE
uniform float u_coat_transmission;
uniform bool u_use_ao;
uniform int u_lobe_samples;     // 0: the split sum's prefiltered lookup; N: lobe_radiance's N samples
uniform samplerCube u_env_base; // the environment itself, with box-filtered mips
uniform float u_env_base_size;  // its face size
uniform bool u_multiscatter;

// The coat's specular albedo at n.v, linear between the table's entries.
float coat_albedo(float n_dot_v) {
  float x = clamp(n_dot_v * float(COAT_ALBEDO_SIZE) - 0.5, 0.0, float(COAT_ALBEDO_SIZE - 1));
  int i = int(x);
  return mix(u_coat_albedo[i], u_coat_albedo[min(i + 1, COAT_ALBEDO_SIZE - 1)], x - float(i));
}

// A visible-normal sample of the GGX lobe for a view v in the frame where n = z (Heitz 2018, as
// core/brdf.h's sample_ggx_vndf).
vec3 sample_ggx_vndf(vec3 v, float alpha, float u1, float u2) {
  vec3 vh = normalize(vec3(alpha * v.x, alpha * v.y, v.z));
  float lensq = vh.x * vh.x + vh.y * vh.y;
  vec3 t1 = lensq > 0.0 ? vec3(-vh.y, vh.x, 0.0) / sqrt(lensq) : vec3(1.0, 0.0, 0.0);
  vec3 t2 = cross(vh, t1);
  float r = sqrt(u1), phi = 2.0 * PI * u2;
  float p1 = r * cos(phi), p2 = r * sin(phi);
  float s = 0.5 * (1.0 + vh.z);
  p2 = (1.0 - s) * sqrt(1.0 - p1 * p1) + s * p2;
  vec3 nh = p1 * t1 + p2 * t2 + sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
  return normalize(vec3(alpha * nh.x, alpha * nh.y, max(1e-6, nh.z)));
}

// The coat lobe's mean radiance, sum w L / sum w over u_lobe_samples visible-normal samples with
// weights w = F(v.h) G2 / G1(v) (each sample's f cos / pdf), L from the environment's mip whose
// texel subtends the sample's share of the lobe, 1 / (N pdf) (filtered importance sampling,
// Krivanek and Colbert 2008, without their +1 level: one more level blurred the default scene's
// liver, FLIP 0.0210 -> 0.0372 at 64 samples). The points are one Fibonacci lattice for every pixel:
// no noise, and the image stays deterministic. The split sum assumes the lobe is round about the
// mirror direction; at grazing views it is stretched and cut by the horizon, and there the
// prefiltered lookup was 20-30% off the reference over the liver's outline.
vec3 lobe_radiance(vec3 n, vec3 v, vec3 p, float n_dot_v) {
  vec3 up = abs(n.z) < 0.999 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
  vec3 tx = normalize(cross(up, n)), ty = cross(n, tx);
  vec3 vl = vec3(dot(v, tx), dot(v, ty), n_dot_v);
  float g1v = 1.0 / (1.0 + ggx_lambda(n_dot_v, u_alpha));
  float texel = 4.0 * PI / (6.0 * u_env_base_size * u_env_base_size);
  vec3 sum = vec3(0.0);
  float weights = 0.0;
  for (int k = 0; k < u_lobe_samples; ++k) {
    vec3 h = sample_ggx_vndf(vl, u_alpha, (float(k) + 0.5) / float(u_lobe_samples), fract(float(k) * 0.6180339887));
    float vh = dot(vl, h);
    vec3 l = 2.0 * vh * h - vl;
    if (l.z <= 0.0 || vh <= 0.0) continue;
    float w = fresnel_dielectric(vh, u_eta) * ggx_g2(l.z, n_dot_v, u_alpha) / g1v;
    float pdf = g1v * ggx_d(h.z, u_alpha) / (4.0 * n_dot_v);  // solid-angle pdf of l
    float lod = max(0.0, 0.5 * log2(1.0 / (float(u_lobe_samples) * pdf * texel)));
    sum += w * textureLod(u_env_base, env_lookup(p, l.x * tx + l.y * ty + l.z * n), lod).rgb;
    weights += w;
  }
  return weights > 0.0 ? sum / weights : vec3(0.0);
}

// n: shading normal (unit, facing the viewer), p: world position, v: unit direction to the camera.
vec3 ibl_shade(vec3 n, vec3 p, vec3 v, vec3 albedo, float ao) {
  float n_dot_v = clamp(dot(n, v), 1e-4, 1.0);

  float view_transmission = 1.0 - fresnel_dielectric(n_dot_v, u_eta);
  // With a proxy the SH9 irradiance is looked up like the reflection, through the proxy along the
  // normal: the SH is the irradiance at the capture point, and a surface elsewhere faces a nearer or
  // farther part of the wall (the relit cavity of rt-reference/fidelity.sh: FLIP 0.143 -> 0.108
  // against the in-cavity truth; the path tracer in the same environment, at 64 spp, 0.115).
  vec3 irradiance = max(sh9_irradiance(env_lookup(p, n)), vec3(0.0));
  vec3 diffuse = irradiance * albedo * ((view_transmission * u_coat_transmission) * (1.0 / PI));

  // u_env_base holds the environment with its intensity applied; the prefiltered mips are baked at 1.
  vec3 prefiltered = u_lobe_samples > 0 ? lobe_radiance(n, v, p, n_dot_v)
                                        : textureLod(u_prefiltered, env_lookup(p, reflect(-v, n)), u_prefiltered_lod).rgb * u_env_intensity;
  vec3 specular = prefiltered * coat_albedo(n_dot_v);
  // Multiscatter energy compensation (Fdez-Aguera 2019, Filament's): the single-scattering lobe keeps
  // E = dfg.x + dfg.y of the energy for F = 1; what it loses comes back, scaled by F0. Off by default:
  // the reference (core/brdf.h) is single-scattering, so this moves the image away from it (the liver
  // at roughness 0.7, rt-reference 128 spp, masked: FLIP 0.0185 -> 0.0186, RMSE 5.357e-3 -> 5.358e-3;
  // with F0 = 0.026 at IOR 1.38 the gain is under 1% of the specular term).
  if (u_multiscatter) {
    vec2 dfg = texture(u_dfg, vec2(n_dot_v, u_dfg_v)).rg;
    specular *= 1.0 + u_f0 * (1.0 / max(dfg.x + dfg.y, 1e-4) - 1.0);
  }

  vec3 color = (diffuse + specular) * (u_use_ao ? ao : 1.0);
  ViewTerms view = view_terms(dot(n, v), u_alpha, view_transmission);
  for (int i = 0; i < LIGHT_COUNT; ++i) {
    vec3 l;
    vec3 e = light_arriving(i, p, l);
    // Zero for n.l <= 0 (tissue_brdf_v is zero there too). Bit i of CAMERA_LIGHTS (defined with
    // LIGHT_COUNT, so the test folds away when the loop unrolls) marks a light at the camera.
    if (((CAMERA_LIGHTS >> i) & 1) != 0) color += tissue_brdf_from_viewer(view, albedo, u_alpha, u_f0) * e * max(view.n_dot_v, 0.0);
    else color += tissue_brdf_v(n, l, v, view, albedo, u_alpha, u_eta) * e * max(dot(n, l), 0.0);
  }
  return color;
}
