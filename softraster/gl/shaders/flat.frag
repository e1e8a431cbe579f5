#version 450
// Flat shading: the face colour of the geometry shader. numpy twin: softraster/lighting_shaders.py::flat_shader.
#include "targets.glsl"

smooth in vec3 g_bary;
flat in vec4 g_color;

void main() {
    frag_color = g_color;
    write_visibility(g_bary);
}
