#version 450
// Flat shading, vertex stage: clip coordinates and world position on to the geometry shader.
#include "vertex_output.glsl"

out vec3 v_world_position;
out vec3 v_bary;

void main() {
    VertexOutput vertex = vertex_output();
    gl_Position = vertex.clip;
    v_world_position = vertex.world_position;
    v_bary = corner;
}
