#version 450
// The report's Z'-buffer: gray = z_e / far, z_e = 2nf / (f + n - z_n (f - n)), z_n = 2 depth - 1
// for the standard depth mapping; z_e = nf / (n + r (f - n)) (n / r at infinity) for reversed Z.
// numpy twin: softraster/shading.py::linear_depth_shader.
#include "targets.glsl"

smooth in vec3 v_bary;

uniform float near;      // camera.near
uniform float far;       // camera.far
uniform int depth_mode;  // 0 standard, 1 reversed, 2 reversed_infinite (softraster.depth_buffer.DEPTH_MODES)

// numpy twin: softraster/shading.py::gray
vec4 gray(float values) {
    return vec4(values, values, values, 1.0);
}

// numpy twin: softraster/depth.py::linearize
float linearize(float depth, float near, float far) {
    float z_n = 2.0 * depth - 1.0;
    return 2.0 * near * far / (far + near - z_n * (far - near));
}

// numpy twin: softraster/depth.py::linearize_reversed
float linearize_reversed(float reversed_depth, float near, float far, bool infinite) {
    if (infinite) {
        return near / reversed_depth;
    }
    return near * far / (near + reversed_depth * (far - near));
}

// numpy twin: softraster/depth.py::eye_distance
float eye_distance(float depth, float near, float far, int depth_mode) {
    if (depth_mode == 0) {
        return linearize(depth, near, far);
    }
    return linearize_reversed(depth, near, far, depth_mode == 2);
}

void main() {
    frag_color = gray(eye_distance(gl_FragCoord.z, near, far, depth_mode) / far);
    write_visibility(v_bary);
}
