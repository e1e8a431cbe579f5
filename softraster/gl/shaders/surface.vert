#version 450
// Vertex shader of the depth, linear_depth, phong and normals programs: clip coordinates
// plus the world position and normal, interpolated perspective-correct (smooth).
#include "vertex_output.glsl"

smooth out vec3 v_world_position;
smooth out vec3 v_world_normal;
smooth out vec3 v_bary;  // the corner's unit vector: interpolates to the original face's barycentrics

void main() {
    VertexOutput vertex = vertex_output();
    gl_Position = vertex.clip;
    v_world_position = vertex.world_position;
    v_world_normal = vertex.world_normal;
    v_bary = corner;
}
