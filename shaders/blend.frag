#version 330
// lipgl warp pass, fragment stage: blend the M base textures with uniform weights.
// with_defines (lipgl/gl/shaders.py) adds "#define M <number of base images>" right after
// the #version line when lipgl/gl/renderer.py builds the program.

#define PAIRS ((M + 1) / 2)

uniform sampler2DArray u_bases;   // layer j = base image j, RGBA8, linear, clamp to edge
uniform float u_weights[M];       // texture weights, >= 0, summing to 1 (checked on the CPU)
uniform float u_mouth_weights[M]; // the mouth region's weights (= u_weights without a mouth rule)
uniform bool u_mouth_on;          // false (GL's default): no mouth region, the factor is not read

in vec4 v_uv[PAIRS];
// .x: the feather of a region, linear across each triangle; 1 for whole frames.
// .y: the mouth factor, 1 inside the mouth region, 0 on the skin, linear in between.
in vec2 v_alpha_mouth;

out vec4 f_color;

void main() {
    float mouth = u_mouth_on ? v_alpha_mouth.y : 0.0;
    vec3 color = vec3(0.0);
    for (int j = 0; j < M; ++j) {
        // Both vectors are uniform, so this branch is coherent: bases with zero
        // weight in both cost no texture fetch.
        if (max(u_weights[j], u_mouth_weights[j]) > 0.0) {
            // exact u_weights[j] where the factor is 0 (the paper's rule)
            float w = mix(u_weights[j], u_mouth_weights[j], mouth);
            vec4 pair = v_uv[j / 2];
            vec2 uv = (j % 2 == 0) ? pair.xy : pair.zw;
            // No mipmaps: level 0 explicitly, no derivatives needed inside the branch.
            color += w * textureLod(u_bases, vec3(uv, float(j)), 0.0).rgb;
        }
    }
    // Whole frames read back RGB only; a region reads the alpha too and blends on the CPU.
    f_color = vec4(color, v_alpha_mouth.x);
}
