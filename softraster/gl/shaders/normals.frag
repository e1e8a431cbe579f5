#version 450
// Debug view: normalize(interpolated world normal) * 0.5 + 0.5; a zero-length normal gives
// (0, 0, 0) * 0.5 + 0.5. numpy twin: softraster/lighting_shaders.py::normals_shader.
#include "targets.glsl"

smooth in vec3 v_world_normal;
smooth in vec3 v_bary;

void main() {
    float length_normal = length(v_world_normal);
    bool degenerate = !(length_normal > 0.0) || isinf(length_normal);
    vec3 unit = degenerate ? vec3(0.0) : normalize(v_world_normal);  // lighting.py::normalize
    frag_color = vec4(unit * 0.5 + 0.5, 1.0);
    write_visibility(v_bary);
}
