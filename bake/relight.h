#pragma once
// Relighting an environment baked from footage for the scene it lights (issue 16 §2). Footage is
// lit by the scope at the camera that filmed it, a few centimetres from the tissue; a simulator's
// liver sits elsewhere, under its own lights. Each texel is taken as a diffuse point of the proxy
// sphere (scene.h EnvironmentDesc::proxy): its radiance is divided by the irradiance the capturing
// camera's scope gave it (the same scope: intensity cancels) and multiplied by what the scene's
// lights give it there, each with its cone and inverse-square falloff. No shadowing, and the
// coat's highlights in the footage are scaled like the rest.
#include "cubemap.h"
#include "scene.h"

namespace envmap {

// cube: the map in its own frame (radiance as filmed); scene: its environment's orientation and
// proxy, and its lights. Returns the cube the scene should be lit by, texel for texel.
CubeMap relight_for_scene(const CubeMap& cube, const Scene& scene);

}  // namespace envmap
