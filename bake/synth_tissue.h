#pragma once
// What the synthetic laparoscope sequences share: the solid tissue texture of the cavity, its wet
// bump-mapped surface, and the camera's own degradations (motion blur, exposure and sensor noise).
// Pure functions of their arguments and the seed (never of the thread count).
#include <cstdint>

#include <glm/vec3.hpp>

#include "image.h"
#include "intrinsics.h"

namespace envmap::synth {

// Solid texture of the cavity wall at world point p (metres): red tissue, yellowish lobulated fat,
// whitish fascia, vessels at three scales, dark spots. `contrast` scales it about the mean tissue
// colour. Linear RGB in [0, 1].
glm::vec3 cavity_albedo(uint32_t seed, float contrast, const glm::vec3& p);
// Wet, gently undulating surface (shading only: the geometry stays exact): the unit normal n tilted
// by the gradients of a broad and a fine height field at p.
glm::vec3 bumped_normal(uint32_t seed, const glm::vec3& p, const glm::vec3& n);

// Motion blur: a box filter of length `len` px along the unit image direction (dx, dy).
Image blur_along(const Image& in, double len, double dx, double dy);
// The camera: linear RGB times `exposure`, to sRGB, plus Gaussian noise of sigma `noise` on the
// 8-bit [0, 1] scale inside the field stop (radius `rim` px about the principal point), clamped
// to [0, 1] like a sensor, back to linear. The noise is a hash of (seed, frame, pixel).
void apply_sensor(Image& img, const Intrinsics& k, double rim, double exposure, double noise, uint32_t seed, int frame);

}  // namespace envmap::synth
