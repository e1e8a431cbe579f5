#version 450
// Debug view: normalize(interpolated world normal) * 0.5 + 0.5; a zero-length normal gives
// (0, 0, 0) * 0.5 + 0.5. numpy twin: softraster/lighting_shaders.py::normals_shader.
#include "targets.glsl"
#include "vectors.glsl"

smooth in vec3 v_world_normal;
smooth in vec3 v_bary;

void main() {
    bool degenerate;
    vec3 unit = normalize_or_zero(v_world_normal, degenerate);
    frag_color = vec4(unit * 0.5 + 0.5, 1.0);
    write_visibility(v_bary);
}
