#pragma once
// Where the liver goes inside a `bake synth --cavity` output, for the in-cavity truth of issue 16:
// scaled to fit and centred at the cavity's environment point (the point its truth cube is seen
// from), the camera between it and the trocar (the scope's side), the scope light at the camera
// with the cavity's intensity and cone, and the cavity itself as the scene's enclosure.
#include <filesystem>

#include <glm/vec3.hpp>

#include "mesh.h"
#include "scene.h"

namespace envmap {

struct CavityPlacement {
  float scale = 1.0f;          // of the liver OBJ as stored
  glm::vec3 translate{0.0f};   // puts the liver's bounding-box centre at the environment point
  Camera camera;               // position and target; fov and resolution are the caller's
  LightDesc scope;             // a kScope light
  EnclosureDesc enclosure;     // cavity.obj with cavity_albedo.png and the cavity's coat
};

// `liver` is the OBJ with the scene's rotation applied (scale and translation are what this finds). fill: the fraction of the largest scale that keeps
// every liver vertex inside the free space seen from the environment point. Errors name the file.
CavityPlacement place_in_cavity(const std::filesystem::path& cavity_dir, const Mesh& liver, float fov_y_deg,
                                float fill = 0.8f);

}  // namespace envmap
