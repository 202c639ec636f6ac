#version 330
// Floor of the GL blend: a full-screen quad, no mesh. benchmarks/render.py inserts
// "#define M <number of base images>" after the #version line, as lipgl does.
// It feeds lipgl's own fragment shader (shaders/blend.frag): texture coordinates are
// the position in [0, 1]^2, the same for every base, so the fragment stage does
// exactly lipgl's work (M weighted fetches from the texture array) without any warp.

#define PAIRS ((M + 1) / 2)

in vec2 a_pos;  // quad corner in [0, 1]^2, y down like lipgl's image coordinates

out vec4 v_uv[PAIRS];

void main() {
    for (int i = 0; i < PAIRS; ++i) {
        v_uv[i] = vec4(a_pos, a_pos);
    }
    // Same mapping as shaders/warp.vert: image row 0 lands in framebuffer row 0.
    gl_Position = vec4(a_pos * 2.0 - 1.0, 0.0, 1.0);
}
