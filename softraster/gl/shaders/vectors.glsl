// Vector helpers shared by the lighting and the normals view. GLSL twin of softraster/lighting.py's
// normalize; dot and reflect are GLSL builtins with the meaning of their numpy twins
// softraster/lighting.py::dot and ::reflect (reflect(I, N) = I - 2 (N . I) N).

// numpy twin: softraster/lighting.py::normalize
// (renamed: GLSL forbids redefining the builtin normalize, whose normalize(0) is NaN on llvmpipe;
// numpy returns (unit, bad): the mask is the out parameter `bad` here)
vec3 normalize_or_zero(vec3 vectors, out bool bad) {
    float length_vectors = length(vectors);
    bad = !(length_vectors > 0.0) || isinf(length_vectors);
    return bad ? vec3(0.0) : normalize(vectors);
}
