// What every vertex shader's main uses: vertex_output(), the vertex stage of the input mode
// (vertex_stage.glsl is vertex_full.glsl or vertex_shared.glsl, see softraster/gl/programs.py)
// with dropped faces moved out of the view volume.

in vec3 corner;  // (1,0,0), (0,1,0), (0,0,1) at a face's corners; (0,0,0): face dropped

// numpy twin: softraster/vertex.py::VertexOutput
struct VertexOutput {
    vec4 clip;
    vec3 world_position;
    vec3 world_normal;
};

// A face with a non-finite vertex is dropped (as softraster/clipping.py::clip_triangles does):
// its corners go outside the x <= w plane, so that the clipper rejects it whole.
const vec4 DROPPED = vec4(0.0, 0.0, 0.0, -1.0);

// vertex_stage(VERTEX_STAGE_INPUTS) of the input mode
#include "vertex_stage.glsl"

// numpy twin: softraster/backends.py::vertex_output
// (numpy's parameters mesh, camera, size, model are this stage's attributes and uniforms; a
// corner of a dropped face, marked by softraster/gl/renderer.py::corner_vectors, gets DROPPED)
VertexOutput vertex_output() {
    VertexOutput vertex = vertex_stage(VERTEX_STAGE_INPUTS);
    if (corner == vec3(0.0)) {
        vertex.clip = DROPPED;
    }
    return vertex;
}
