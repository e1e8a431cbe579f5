#version 450
// Phong shading: world position and normal interpolated, the normal renormalised (in
// phong_lighting), the report's lighting per fragment. numpy twin: softraster/lighting_shaders.py::phong_shader.
#include "targets.glsl"
#include "lighting.glsl"

smooth in vec3 v_world_position;
smooth in vec3 v_world_normal;
smooth in vec3 v_bary;

void main() {
    frag_color = phong_lighting(v_world_position, v_world_normal, eye, lights, material);
    write_visibility(v_bary);
}
