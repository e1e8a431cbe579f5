// The render targets every program writes: softraster.framebuffer.Framebuffer's arrays.
//   0: colour       RGBA32F   Framebuffer.color
//   1: depth copy   R32F      Framebuffer.depth (gl_FragCoord.z; the DEPTH_COMPONENT32F buffer holds the same)
//   2: triangle id  R32I      Framebuffer.triangle_id (gl_PrimitiveID = face index: drawn unindexed;
//                             plus primitive_offset, the object's first face in a scene of several
//                             objects, one draw call each: softraster/objects.py::combine)
//   3: barycentrics RGBA32F   Framebuffer.bary (xyz)
layout(location = 0) out vec4 frag_color;
layout(location = 1) out float frag_depth;
layout(location = 2) out int frag_triangle;
layout(location = 3) out vec4 frag_bary;

uniform int primitive_offset;  // 0 for one mesh

// numpy twin: softraster/fragments.py::Fragments (depth, face, bary of a visible pixel)
void write_visibility(vec3 bary) {
    frag_depth = gl_FragCoord.z;
    frag_triangle = gl_PrimitiveID + primitive_offset;
    frag_bary = vec4(bary, 0.0);
}
