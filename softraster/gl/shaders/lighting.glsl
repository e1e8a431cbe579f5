// The report's lighting equations, GLSL twin of softraster/lighting.py.
// Every function has the name and the parameter names of its numpy twin.
//
//     I_a = k_a
//     I_d = max(N . L, 0) k_d
//     I_s = max(R . V, 0)^n k_s,   R = reflect(-L, N)   (Blinn-Phong: max(N . H, 0)^n)
//     colour = I_a + sum_lights light_colour * (I_d + I_s),  alpha 1, no clamp
//
// Vectors are normalised with normalize_or_zero (vectors.glsl), the twin of numpy's normalize: a
// zero-length vector (a light exactly on the surface) gives (0, 0, 0), never NaN.
#include "vectors.glsl"

#define MAX_LIGHTS 8
#define REFLECTION_PHONG 0
#define REFLECTION_BLINN_PHONG 1

// numpy twin: softraster/lighting.py::PointLight
struct PointLight {
    vec3 position;
    vec3 color;
};

// numpy twin: softraster/lighting.py::Material (model: REFLECTION_PHONG or REFLECTION_BLINN_PHONG)
struct Material {
    vec3 ambient;
    vec3 diffuse;
    vec3 specular;
    float shininess;
    int model;
};

uniform vec3 eye;                      // camera.eye, world space
uniform int light_count;               // 1 .. MAX_LIGHTS: len(lights)
uniform PointLight lights[MAX_LIGHTS];
uniform Material material;

// numpy twin: softraster/lighting.py::ambient
vec3 ambient(Material material) {
    return material.ambient;
}

// numpy twin: softraster/lighting.py::diffuse
vec3 diffuse(vec3 normal, vec3 light_dir, Material material) {
    return max(dot(normal, light_dir), 0.0) * material.diffuse;
}

// numpy twin: softraster/lighting.py::specular
vec3 specular(vec3 normal, vec3 light_dir, vec3 view_dir, Material material) {
    float cosine;
    if (material.model == REFLECTION_BLINN_PHONG) {
        bool unused;
        vec3 half_vector = normalize_or_zero(light_dir + view_dir, unused);  // numpy: half ("half" is reserved in GLSL)
        cosine = dot(normal, half_vector);
    } else {
        cosine = dot(reflect(-light_dir, normal), view_dir);  // builtin reflect = lighting.py::reflect
    }
    return pow(max(cosine, 0.0), material.shininess) * material.specular;
}

// numpy twin: softraster/lighting.py::phong_lighting (the first light_count entries of lights).
// A zero-length (or non-finite) normal gives the ambient term only, as its twin's `degenerate` mask.
vec4 phong_lighting(vec3 position, vec3 normal, vec3 eye, PointLight lights[MAX_LIGHTS], Material material) {
    bool degenerate;
    bool unused;
    vec3 unit_normal = normalize_or_zero(normal, degenerate);
    vec3 view_dir = normalize_or_zero(eye - position, unused);
    vec3 rgb = ambient(material);
    for (int k = 0; k < light_count; ++k) {
        vec3 light_dir = normalize_or_zero(lights[k].position - position, unused);
        rgb += lights[k].color * (diffuse(unit_normal, light_dir, material)
                                  + specular(unit_normal, light_dir, view_dir, material));
    }
    if (degenerate) {
        rgb = ambient(material);
    }
    return vec4(rgb, 1.0);
}
