in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_light;
uniform sampler2D u_tex;        // upper (adaxial) side
uniform sampler2D u_tex_lower;  // lower (abaxial) side, when u_two_sided
uniform int u_two_sided;
uniform int u_part;
uniform vec3 u_color;
uniform int u_silhouette;       // 1: leaf pixels white, the rest black (Renderer.silhouette)
#ifndef CLASSIC
uniform vec3 u_leaf_trans;      // sunlight through the lamina, x albedo
#endif
out vec4 f_color;

void main() {
    if (u_silhouette != 0) {  // the lit path's coverage (its alpha test), unlit, no fog
        if (u_part == 0) {
            vec4 a = (gl_FrontFacing || u_two_sided == 0) ? texture(u_tex, v_uv)
                                                          : texture(u_tex_lower, v_uv);
            if (a.a < 0.5) discard;
        }
        f_color = vec4(vec3(u_part == 2 ? 0.0 : 1.0), 1.0);
        return;
    }
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_world);
    vec3 L = u_sun_dir;
    vec3 col;
    if (u_part == 0) {
        bool upper = gl_FrontFacing;
        // Both sides' images share one frame (uvs); the lower one only where it is seen.
        vec4 tex = (upper || u_two_sided == 0) ? texture(u_tex, v_uv)
                                               : texture(u_tex_lower, v_uv);
        if (tex.a < 0.5) discard;
        vec3 albedo = pow(tex.rgb, vec3(2.2));
        if (!upper) {
            n = -n;
            // One image for both sides: the abaxial side of Cornus walteri is paler.
            if (u_two_sided == 0) albedo = mix(albedo, vec3(0.20, 0.27, 0.13), 0.55) * 1.25;
        }
        float ndl = dot(n, L);
        float vis = sun_visibility(v_light, u_penumbra, 0.0015);
        float diff = max(ndl, 0.0);
        vec3 h = normalize(L + v);
        float spec = (upper ? 0.22 : 0.04) * pow(max(dot(n, h), 0.0), upper ? 48.0 : 12.0)
                     * step(0.0, ndl);
#ifdef CLASSIC
        // Light through the lamina (a thin leaf transmits yellow-green light).
        float trans = max(-ndl, 0.0) * (0.35 + 0.65 * pow(max(dot(-v, L), 0.0), 4.0));
        vec3 trans_col = albedo * vec3(1.5, 1.9, 0.6) * 0.55;
        vec3 amb = mix(u_ground_color * 1.5, mix(u_sky_zenith, u_sky_horizon, 0.4),
                       0.5 + 0.5 * n.y) * 0.6;
#else
        // Sunlight through the lamina, seen from its shaded side: diffuse transmission
        // (the sun's cosine on the far side) and a forward-scattered lobe toward the sun,
        // so a leaf between the eye and the sun glows yellow-green.
        float fwd = max(dot(-v, L), 0.0);
        float trans = max(-ndl, 0.0) * (0.45 + 1.6 * pow(fwd, 6.0));
        vec3 trans_col = albedo * u_leaf_trans;
        vec3 amb = ambient(n);
#endif
        col = albedo * amb + vis * u_sun_color * (albedo * diff + trans_col * trans + spec);
    } else {
        if (!gl_FrontFacing) n = -n;
        vec3 albedo = u_color;
        float ndl = max(dot(n, L), 0.0);
        float vis = sun_visibility(v_light, u_penumbra, 0.002);
#ifdef CLASSIC
        vec3 amb = mix(u_ground_color * 1.5, mix(u_sky_zenith, u_sky_horizon, 0.4),
                       0.5 + 0.5 * n.y) * 0.5;
#else
        vec3 amb = ambient(n);
#endif
        vec3 h = normalize(L + v);
        float spec = 0.06 * pow(max(dot(n, h), 0.0), 24.0) * step(0.0, ndl);
        col = albedo * amb + vis * u_sun_color * (albedo * ndl + spec);
    }
    f_color = vec4(to_srgb(apply_fog(col, v_world)), 1.0);
}
