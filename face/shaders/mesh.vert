#version 330 core
// The talking head's shading, lit per vertex (Gouraud): the metallic-roughness model that
// pyrender's own mesh.frag evaluates per fragment (Lambert diffuse, GGX distribution, Schlick
// Fresnel, Smith-Schlick geometry), evaluated here once per vertex. On a software renderer
// (Mesa's llvmpipe) the fragments are most of a frame's cost; a head of a few thousand
// vertices seen at 640x480 has triangles a few pixels wide, so interpolating the lit colour
// looks the same. Only directional lights and vertex colours are supported: what the head
// uses. The attribute locations and uniform names are pyrender's (it sets them).

layout(location = 0) in vec3 position;
#ifdef NORMAL_LOC
layout(location = NORMAL_LOC) in vec3 normal;
#endif
#ifdef COLOR_0_LOC
layout(location = COLOR_0_LOC) in vec4 color_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;

struct DirectionalLight {
    vec3 color;
    float intensity;
    vec3 direction;
};

struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
};

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
uniform vec3 cam_pos;
uniform vec3 ambient_light;
uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;

out vec4 lit_color;

const float PI = 3.141592653589793;
const float MIN_ROUGHNESS = 0.04;

void main()
{
    vec4 world = M * inst_m * vec4(position, 1.0);
    gl_Position = P * V * world;

    vec4 base = material.base_color_factor;
#ifdef COLOR_0_LOC
    vec4 tint = color_0;
#else
    vec4 tint = vec4(1.0);
#endif
    float rough = clamp(material.roughness_factor, MIN_ROUGHNESS, 1.0);
    float metal = clamp(material.metallic_factor, 0.0, 1.0);
    vec3 c_diff = base.rgb * (1.0 - MIN_ROUGHNESS) * (1.0 - metal);
    vec3 f0 = mix(vec3(MIN_ROUGHNESS), base.rgb, metal);

    vec3 color = base.rgb * ambient_light;
#ifdef NORMAL_LOC
    vec3 n = normalize(mat3(transpose(inverse(M * inst_m))) * normal);
    vec3 v = normalize(cam_pos - world.xyz);
    // Double-sided parts seen from behind (the mouth's inside) are lit from their front.
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    float a = rough * rough;
    float a2 = a * a;
    float k = (rough + 1.0) * (rough + 1.0) / 8.0;
    float nv = clamp(abs(dot(n, v)), 0.001, 1.0);
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = normalize(-directional_lights[i].direction);
        vec3 h = normalize(l + v);
        float nl = clamp(dot(n, l), 0.001, 1.0);
        float nh = clamp(dot(n, h), 0.0, 1.0);
        float vh = clamp(dot(v, h), 0.0, 1.0);
        vec3 F = f0 + (1.0 - f0) * pow(1.0 - vh, 5.0);
        float G = (nv / (nv * (1.0 - k) + k)) * (nl / (nl * (1.0 - k) + k));
        float d = nh * nh * (a2 - 1.0) + 1.0;
        float D = a2 / (PI * d * d);
        vec3 radiance = directional_lights[i].intensity * directional_lights[i].color;
        vec3 brdf = (1.0 - F) * c_diff / PI + F * G * D / (4.0 * nl * nv + 0.001);
        color += nl * radiance * brdf;
    }
#endif
    color += material.emissive_factor;
    color *= tint.rgb;
    lit_color = vec4(pow(clamp(color, 0.0, 1.0), vec3(1.0 / 2.2)), base.a * tint.a);
}
