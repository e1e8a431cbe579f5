#version 450
// Flat shading as the report's geometry shader: the face normal normalize(cross(b - a, c - a))
// of the world-space corners, the report's lighting at the centroid (a + b + c) / 3, one colour
// for the whole face. numpy twin: softraster/lighting_shaders.py::flat_shader.
#include "lighting.glsl"

layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

in vec3 v_world_position[];
in vec3 v_bary[];

smooth out vec3 g_bary;
flat out vec4 g_color;

// numpy twin: softraster/lighting_shaders.py::face_normal_and_centroid
// (numpy returns (normal, centroid): they are the out parameters here, the normal unnormalised
// (phong_lighting normalises it, as its twin does); numpy's `centroid` is `centroid_point` here:
// `centroid` is a GLSL keyword)
void face_normal_and_centroid(vec3 world_corners[3], out vec3 normal, out vec3 centroid_point) {
    vec3 a = world_corners[0];
    vec3 b = world_corners[1];
    vec3 c = world_corners[2];
    normal = cross(b - a, c - a);
    centroid_point = (a + b + c) / 3.0;
}

void main() {
    vec3 world_corners[3] = vec3[3](v_world_position[0], v_world_position[1], v_world_position[2]);
    vec3 normal;
    vec3 centroid_point;
    face_normal_and_centroid(world_corners, normal, centroid_point);
    vec4 face_color = phong_lighting(centroid_point, normal, eye, lights, material);
    for (int k = 0; k < 3; ++k) {
        gl_Position = gl_in[k].gl_Position;
        gl_PrimitiveID = gl_PrimitiveIDIn;  // the face index, as without a geometry shader
        g_bary = v_bary[k];
        g_color = face_color;
        EmitVertex();
    }
    EndPrimitive();
}
