#pragma once
// Relighting an environment baked from footage for the scene it lights (issue 16 §2). Footage is
// lit by the scope at the camera that filmed it, a few centimetres from the tissue; a simulator's
// liver sits elsewhere, under its own lights. Each texel is taken as a diffuse point of the proxy
// sphere (scene.h EnvironmentDesc::proxy): its radiance is divided by the irradiance the capturing
// camera's scope gave it (the same scope: intensity cancels) and multiplied by what the scene's
// lights give it there, each with its cone and inverse-square falloff. No shadowing, and the
// coat's highlights in the footage are scaled like the rest.
//
// The cavity's interreflection is added as an integrating sphere's (the proxy is closed): light
// bounced between the walls reaches every wall point alike, as irradiance
// E = (mean over the proxy's area of albedo x direct irradiance) / (1 - mean albedo), per channel,
// the albedo being each texel's radiance over what filmed it (times pi). Measured on
// rt-reference/fidelity.sh's cavity (256 px, 8 frames), FLIP over the liver against the in-cavity
// truth: relit ibl 0.106 -> 0.103, relit-complete ibl 0.109 -> 0.102, path traced in the relit
// cube 0.114 -> 0.098. The walls the scope lights only at a grazing angle (above and below the
// liver) are lit mostly by that bounce.
//
// The albedo assumes the footage holds the filming scope's direct light alone, as `bake synth
// --cavity`'s does. Real footage holds its cavity's bounce too, and then the albedo reads high by
// (1 + filmed bounce / filmed direct), counting the bounce twice; relighting needs poses and depth,
// which real footage here lacks. Where the frames saw only part of the sphere (about 10 % of the
// texels in fidelity.sh's cavity), the means are mostly over the fill's texels, whose radiance was
// filmed elsewhere.
#include "cubemap.h"
#include "scene.h"

namespace envmap {

struct RelightOptions {
  bool interreflection = true;  // false: the scene's lights' direct light alone
};

// cube: the map in its own frame (radiance as filmed); scene: its environment's orientation and
// proxy, and its lights. Returns the cube the scene should be lit by, texel for texel.
CubeMap relight_for_scene(const CubeMap& cube, const Scene& scene, const RelightOptions& options = {});

}  // namespace envmap
