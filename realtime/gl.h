#pragma once
// The one way realtime code sees OpenGL: glvnd's libOpenGL exports every core entry point, so the
// prototypes are enough (no loader library, no copies of one).
#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>
