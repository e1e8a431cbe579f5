#version 450
// Gouraud shading: the report's lighting per vertex, in world space; the colour is interpolated
// perspective-correct (smooth). numpy twin: softraster/lighting_shaders.py::gouraud_shader.
#include "vertex_output.glsl"
#include "lighting.glsl"

smooth out vec4 v_color;
smooth out vec3 v_bary;

void main() {
    VertexOutput vertex = vertex_output();
    gl_Position = vertex.clip;
    v_color = phong_lighting(vertex.world_position, vertex.world_normal, eye, lights, material);
    v_bary = corner;
}
