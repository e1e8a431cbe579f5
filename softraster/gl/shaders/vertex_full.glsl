// Vertex stage of mode "full": GL computes the clip coordinates from float32 copies of the
// float64 matrices of softraster.transforms, in the order numpy does. numpy twin:
// softraster/vertex.py::vertex_stage (the attributes are named after its arguments: `positions`
// and `normals` hold this vertex's row).

in vec3 positions;  // object space, one vertex per face corner (drawn unindexed)
in vec3 normals;    // object space

uniform mat4 projection;     // softraster.transforms.perspective, as float32
uniform mat4 view;           // softraster.transforms.look_at
uniform mat4 model;          // softraster.transforms.model_matrix
uniform mat3 normal_matrix;  // softraster.transforms.normal_matrix(model) (float64, then float32): numpy computes it
                             // inside vertex_stage, GL gets it computed (its float32 inverse would differ)

#define VERTEX_STAGE_INPUTS positions, normals, model, view, projection

// numpy twin: softraster/vertex.py::vertex_stage
// numpy: world = homogeneous @ model.T; clip = world @ (projection @ view).T, i.e. (P V) (M p):
// the same products in the same order here.
VertexOutput vertex_stage(vec3 positions, vec3 normals, mat4 model, mat4 view, mat4 projection) {
    VertexOutput vertex;
    vec4 homogeneous = vec4(positions, 1.0);
    vec4 world = model * homogeneous;
    vertex.clip = (projection * view) * world;
    vertex.world_position = world.xyz;
    vertex.world_normal = normal_matrix * normals;
    return vertex;
}
