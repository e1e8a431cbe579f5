#version 450
// The report's Z-buffer: gray = window depth. numpy twin: softraster/shading.py::depth_shader.
#include "targets.glsl"

smooth in vec3 v_bary;

// numpy twin: softraster/shading.py::gray
vec4 gray(float values) {
    return vec4(values, values, values, 1.0);
}

void main() {
    frag_color = gray(gl_FragCoord.z);
    write_visibility(v_bary);
}
