#version 450
// Gouraud shading: the interpolated vertex colour. numpy twin: softraster/lighting_shaders.py::gouraud_shader.
#include "targets.glsl"

smooth in vec4 v_color;
smooth in vec3 v_bary;

void main() {
    frag_color = v_color;
    write_visibility(v_bary);
}
