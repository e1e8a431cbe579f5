// Vertex stage of mode "full": GL computes the clip coordinates from float32 copies of the
// float64 matrices of softraster.transforms. numpy twin: softraster/vertex.py::vertex_stage.

in vec3 position;   // object space, one vertex per face corner (drawn unindexed)
in vec3 normal;     // object space
in vec3 corner;     // (1,0,0), (0,1,0), (0,0,1) at a face's corners; (0,0,0): face dropped

uniform mat4 projection;     // softraster.transforms.perspective, as float32
uniform mat4 view;           // softraster.transforms.look_at
uniform mat4 model;          // softraster.transforms.model_matrix
uniform mat3 normal_matrix;  // softraster.transforms.normal_matrix(model): inverse transpose of M[:3, :3]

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
    vec4 world = model * vec4(position, 1.0);
    vertex.clip = projection * view * model * vec4(position, 1.0);
    vertex.world_position = world.xyz;
    vertex.world_normal = normal_matrix * normal;
    if (corner == vec3(0.0)) {
        vertex.clip = DROPPED;
    }
    return vertex;
}
