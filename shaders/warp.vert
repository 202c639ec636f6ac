#version 330
// lipgl warp pass, vertex stage.
// with_defines (lipgl/gl/shaders.py) adds "#define M <number of base images>" right after
// the #version line when lipgl/gl/renderer.py builds the program.

// Two bases share one vec4: base 2i in .xy, base 2i+1 in .zw (keeps the attribute count low).
#define PAIRS ((M + 1) / 2)

uniform vec2 u_to_ndc;  // (2 / W, 2 / H) of the base images

// Target vertex position in base-image pixels (x right, y down) in .xy; in .z the
// vertex's blend alpha (1 for a whole frame; a region's feather falls to 0 at its
// outer ring); in .w its mouth factor (1 on the mouth region's points, else 0: which
// weight vector the fragment takes). Packed with the position: no attribute of their own.
in vec4 a_pos;
in vec4 a_uv[PAIRS];    // where this vertex sits in each base image, in [0, 1] texture space

out vec4 v_uv[PAIRS];
out vec2 v_alpha_mouth;  // (alpha, mouth factor), one varying vector for both

void main() {
    for (int i = 0; i < PAIRS; ++i) {
        v_uv[i] = a_uv[i];
    }
    v_alpha_mouth = a_pos.zw;
    // y is deliberately not flipped: image row 0 (the top) lands in framebuffer row 0,
    // which glReadPixels returns first, so the read-back array is already top-left origin.
    // The viewport is the output size, so other output sizes need no change here.
    gl_Position = vec4(a_pos.xy * u_to_ndc - 1.0, 0.0, 1.0);
}
