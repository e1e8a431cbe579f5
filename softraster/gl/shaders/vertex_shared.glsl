// Vertex stage of mode "shared": GL gets softraster.clip_coordinates(...) as gl_Position and the
// world position and normal of softraster.pipeline.vertex_output, so that only clipping,
// rasterization and shading are compared. numpy twin: softraster/vertex.py::vertex_stage.

in vec4 clip;            // VertexOutput.clip, float32 as the numpy clipper consumes it
in vec3 world_position;  // VertexOutput.world_position, rounded to float32
in vec3 world_normal;    // VertexOutput.world_normal, rounded to float32
in vec3 corner;          // (1,0,0), (0,1,0), (0,0,1) at a face's corners; (0,0,0): face dropped

// numpy twin: softraster/vertex.py::VertexOutput
struct VertexOutput {
    vec4 clip;
    vec3 world_position;
    vec3 world_normal;
};

// A face with a non-finite vertex is dropped (as softraster/clipping.py::clip_triangles does):
// its corners go outside the x <= w plane, so that the clipper rejects it whole.
const vec4 DROPPED = vec4(0.0, 0.0, 0.0, -1.0);

// numpy twin: softraster/vertex.py::vertex_stage
VertexOutput vertex_stage() {
    VertexOutput vertex;
    vertex.clip = clip;
    vertex.world_position = world_position;
    vertex.world_normal = world_normal;
    if (corner == vec3(0.0)) {
        vertex.clip = DROPPED;
    }
    return vertex;
}
