// Vertex stage of mode "shared": GL gets softraster.clip_coordinates(...) as gl_Position and the
// world position and normal of softraster.backends.vertex_output, so that only clipping,
// rasterization and shading are compared. numpy twin: softraster/vertex.py::vertex_stage, whose
// result (a VertexOutput) arrives here as the attributes: its fields are the parameters.

in vec4 clip;            // VertexOutput.clip, float32 as the numpy clipper consumes it
in vec3 world_position;  // VertexOutput.world_position, rounded to float32
in vec3 world_normal;    // VertexOutput.world_normal, rounded to float32

#define VERTEX_STAGE_INPUTS clip, world_position, world_normal

// numpy twin: softraster/vertex.py::vertex_stage
// (mode shared: the parameters are the fields of numpy's VertexOutput, computed by numpy)
VertexOutput vertex_stage(vec4 clip, vec3 world_position, vec3 world_normal) {
    VertexOutput vertex;
    vertex.clip = clip;
    vertex.world_position = world_position;
    vertex.world_normal = world_normal;
    return vertex;
}
