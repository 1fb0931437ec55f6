#version 330 core
// `ibl`, deferred, first pass: which triangle covers each pixel (a visibility buffer), nothing else.
// The mesh's triangles cover ~10 pixels each on the demo view and llvmpipe shades whole 4x4 blocks,
// so most of a triangle's shader lanes run for pixels it does not cover: this pass keeps that waste
// as cheap as it can be (no varyings, one 32-bit target), and ibl_deferred.frag then rebuilds each
// covered pixel's inputs and shades it, in full blocks.
out uint triangle_plus_one;  // 0 where no triangle was drawn

void main() { triangle_plus_one = uint(gl_PrimitiveID) + 1u; }
