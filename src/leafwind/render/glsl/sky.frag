in vec2 v_ndc;
uniform mat4 u_inv_viewproj;
uniform mat4 u_viewproj;
uniform mat4 u_light_vp;
uniform float u_ground_y;
uniform float u_ground_on;
uniform float u_ground_scale;
#ifndef CLASSIC
uniform sampler2D u_ground_tex;  // tileable detail: R blades, G clumps, B patches, A soil
#endif
out vec4 f_color;

#ifdef CLASSIC
float hash(vec2 p) { return fract(sin(dot(p, vec2(12.9898, 78.233))) * 43758.5453); }
float vnoise(vec2 p) {
    vec2 i = floor(p);
    vec2 f = fract(p);
    f = f * f * (3.0 - 2.0 * f);
    return mix(mix(hash(i), hash(i + vec2(1, 0)), f.x),
               mix(hash(i + vec2(0, 1)), hash(i + vec2(1, 1)), f.x), f.y);
}
#else
// One layer of the ground texture, tile metres a side, turned by rot: sampled with the
// pixel's footprint (the ground point's screen derivatives), so its mip level averages
// away what is smaller than a pixel: sharp near the eye, no shimmer far away.
vec4 layer(vec2 p, vec2 dx, vec2 dy, float tile, mat2 rot) {
    float s = 1.0 / tile;
    return textureGrad(u_ground_tex, rot * p * s, rot * dx * s, rot * dy * s);
}

// Albedo of grass and soil at ground point p (metres), from layers of one texture
// between 0.25 m and 90 m: blades; tufts, clumps and bare soil; patches of dry grass;
// and the same at a large scale.
vec3 ground_albedo(vec2 p, vec2 dx, vec2 dy) {
    const mat2 R1 = mat2(0.8, 0.6, -0.6, 0.8);
    const mat2 R2 = mat2(-0.28, 0.96, -0.96, -0.28);
    const mat2 R3 = mat2(0.6, -0.8, 0.8, 0.6);
    float blades = layer(p, dx, dy, 0.25, mat2(1.0)).r;
    vec4 tufts = layer(p, dx, dy, 1.3, R1);
    vec4 patches = layer(p, dx, dy, 13.0, R2);
    vec4 big = layer(p, dx, dy, 90.0, R3);
    vec3 lush = u_ground_color * vec3(0.85, 1.00, 0.80);
    vec3 dry = u_ground_color * vec3(1.40, 1.15, 0.85);
    vec3 soil = vec3(0.105, 0.075, 0.050);
    float d = smoothstep(0.40, 0.75, 0.55 * patches.b + 0.45 * big.b);
    vec3 c = mix(lush, dry, d);
    // Bare soil between the clumps where the grass is sparse.
    float bare = smoothstep(0.62, 0.85, 0.5 * tufts.a + 0.3 * patches.a + 0.2 * big.a);
    c = mix(c, soil, bare * 0.8);
    c *= (0.70 + 0.60 * tufts.g) * (0.80 + 0.40 * patches.g);
    c *= mix((0.45 + 1.10 * blades) * (0.55 + 0.90 * tufts.r), 1.0, bare * 0.6);
    return c;
}
#endif

void main() {
    vec4 a = u_inv_viewproj * vec4(v_ndc, -1.0, 1.0);
    vec4 b = u_inv_viewproj * vec4(v_ndc, 1.0, 1.0);
    vec3 p0 = a.xyz / a.w;
    vec3 dir = normalize(b.xyz / b.w - p0);
    vec3 col;
#ifndef CLASSIC
    // The ground point for every pixel (derivatives need them all; above the horizon a
    // far point stands in).
    float tg = (u_ground_y - p0.y) / min(dir.y, -1e-4);
    vec2 gp = (p0 + tg * dir).xz;
    vec2 gdx = dFdx(gp);
    vec2 gdy = dFdy(gp);
#endif
    if (u_ground_on > 0.5 && dir.y < 0.0 && p0.y > u_ground_y) {
        // The ground plane, ray-cast here so it needs no geometry and no far plane.
        float t = (u_ground_y - p0.y) / dir.y;
        vec3 w = p0 + t * dir;
        vec4 lp = u_light_vp * vec4(w, 1.0);
        float vis = sun_visibility(lp, u_penumbra * 2.5, 0.001);
#ifdef CLASSIC
        // Soft, large-scale variation of the ground (smooth value noise, two octaves).
        vec2 g2 = w.xz / u_ground_scale;
        float m = 0.8 + 0.25 * vnoise(g2) + 0.12 * vnoise(g2 * 4.7);
        vec3 albedo = u_ground_color * m * mix(vec3(1.0), vec3(1.25, 1.0, 0.7),
                                               vnoise(w.xz / u_ground_scale * 0.37 + 7.0));
        vec3 amb = mix(u_sky_zenith, u_sky_horizon, 0.5) * 0.75;
#else
        vec3 albedo = ground_albedo(gp, gdx, gdy);
        vec3 amb = u_amb_sky;
#endif
        vec3 g = albedo * (amb + vis * u_sun_color * max(u_sun_dir.y, 0.0));
#ifdef CLASSIC
        col = apply_fog(g, w);
#else
        // The haze over the ground as a standing eye (1.6 m) sees it at this angle below
        // the horizon: from a lower eye (a leaf above the grass) the plane's horizon would
        // be a few metres away, a hard line against the sky.
        float hf = max(p0.y - u_ground_y, 1.6);
        col = apply_fog(g, u_eye + dir * (hf / -dir.y));
#endif
        vec4 clip = u_viewproj * vec4(w, 1.0);
        gl_FragDepth = clamp(clip.z / clip.w * 0.5 + 0.5, 0.0, 0.999999);
    } else {
        col = sky_color(dir);
        gl_FragDepth = 0.999999;
    }
    f_color = vec4(to_srgb(col), 1.0);
}
