#version 450
// The report's Z'-buffer: gray = z_e / far, z_e = 2nf / (f + n - z_n (f - n)), z_n = 2 depth - 1.
// numpy twin: softraster/shading.py::linear_depth_shader.
#include "targets.glsl"

smooth in vec3 v_bary;

uniform float near;  // camera.near
uniform float far;   // camera.far

// numpy twin: softraster/shading.py::gray
vec4 gray(float values) {
    return vec4(values, values, values, 1.0);
}

// numpy twin: softraster/depth.py::linearize
float linearize(float depth, float near, float far) {
    float z_n = 2.0 * depth - 1.0;
    return 2.0 * near * far / (far + near - z_n * (far - near));
}

void main() {
    frag_color = gray(linearize(gl_FragCoord.z, near, far) / far);
    write_visibility(v_bary);
}
