#version 330
// lipgl warp pass, fragment stage: blend the M base textures with uniform weights.
// render.py inserts "#define M <number of base images>" right after the #version line.

#define PAIRS ((M + 1) / 2)

uniform sampler2DArray u_bases;  // layer j = base image j, RGBA8, linear, clamp to edge
uniform float u_weights[M];      // texture weights, >= 0, summing to 1 (checked on the CPU)

in vec4 v_uv[PAIRS];
in float v_alpha;  // the feather of a region, linear across each triangle; 1 for whole frames

out vec4 f_color;

void main() {
    vec3 color = vec3(0.0);
    for (int j = 0; j < M; ++j) {
        float w = u_weights[j];
        // The weights are uniform, so this branch is coherent: bases with zero
        // weight cost no texture fetch.
        if (w > 0.0) {
            vec4 pair = v_uv[j / 2];
            vec2 uv = (j % 2 == 0) ? pair.xy : pair.zw;
            // No mipmaps: level 0 explicitly, no derivatives needed inside the branch.
            color += w * textureLod(u_bases, vec3(uv, float(j)), 0.0).rgb;
        }
    }
    // Whole frames read back RGB only; a region reads the alpha too and blends on the CPU.
    f_color = vec4(color, v_alpha);
}
