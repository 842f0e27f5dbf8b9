uniform vec3 u_sun_dir;      // towards the sun
uniform vec3 u_sun_color;
uniform vec3 u_sky_zenith;
uniform vec3 u_sky_horizon;
uniform vec3 u_ground_color;
uniform vec3 u_eye;
uniform sampler2DShadow u_shadow;
uniform float u_shadow_texel;
uniform float u_penumbra;    // shadow-map texels
uniform int u_shadow_on;
#ifdef CLASSIC
uniform float u_fog_start;
uniform float u_fog_end;
#else
uniform vec3 u_amb_sky;      // sky light on an upward normal (radiance x albedo = colour)
uniform vec3 u_amb_ground;   // light bounced off the ground, on a downward normal
uniform float u_fog_density; // extinction, 1/m
uniform float u_exposure;
uniform float u_sun_cos;     // cos of the sun disc's apparent radius
#endif

const vec2 POISSON[12] = vec2[](
    vec2(-0.326, -0.406), vec2(-0.840, -0.074), vec2(-0.696, 0.457), vec2(-0.203, 0.621),
    vec2(0.962, -0.195), vec2(0.473, -0.480), vec2(0.519, 0.767), vec2(0.185, -0.893),
    vec2(0.507, 0.064), vec2(0.896, 0.412), vec2(-0.322, -0.933), vec2(-0.792, -0.598));

// Percentage-closer soft shadows, lite (Fernando 2005): the mean depth of the blockers
// near the receiver (centre + 8 taps) sets the filter radius, so a shadow is crisp where
// the occluder is close and widens with the receiver-blocker distance. No blocker found:
// lit, without the 12 filter taps (most of the ground, so it costs less than plain PCF).
// u_pcss_scale = 0 keeps plain PCF at the caller's fixed radius.
uniform sampler2D u_shadow_depth;  // the shadow map's raw depths (no compare)
uniform float u_pcss_scale;        // penumbra radius, texels per unit of light depth
uniform float u_pcss_min;          // narrowest penumbra radius, texels
uniform float u_pcss_max;          // widest penumbra (and blocker search) radius, texels

// Interleaved gradient noise (Jimenez 2014): a fixed per-pixel value in [0, 1).
float ign() {
    return fract(52.9829189 * fract(dot(gl_FragCoord.xy, vec2(0.06711056, 0.00583715))));
}

float sun_visibility(vec4 light_pos, float radius, float bias) {
    if (u_shadow_on == 0) return 1.0;
    vec3 p = light_pos.xyz / light_pos.w * 0.5 + 0.5;
    if (p.x < 0.0 || p.x > 1.0 || p.y < 0.0 || p.y > 1.0 || p.z > 1.0) return 1.0;
    float z = p.z - bias;
    if (u_pcss_scale > 0.0) {
        float d0 = texture(u_shadow_depth, p.xy).r;
        float blockers = d0 < z ? d0 : 0.0;
        float n = d0 < z ? 1.0 : 0.0;
        for (int i = 0; i < 8; i++) {
            float d = texture(u_shadow_depth,
                              p.xy + POISSON[i] * u_pcss_max * u_shadow_texel).r;
            if (d < z) { blockers += d; n += 1.0; }
        }
        if (n == 0.0) return 1.0;
        radius = clamp((z - blockers / n) * u_pcss_scale, u_pcss_min, u_pcss_max);
    }
    // A per-pixel turn of the tap pattern makes a wide filter's 12 taps a fine grain
    // instead of 12 ghost copies of thin occluders.
    float a = 6.2831853 * ign();
    mat2 rot = u_pcss_scale > 0.0 ? mat2(cos(a), sin(a), -sin(a), cos(a)) : mat2(1.0);
    float sum = 0.0;
    for (int i = 0; i < 12; i++) {
        sum += texture(u_shadow, vec3(p.xy + rot * POISSON[i] * radius * u_shadow_texel, z));
    }
    return sum / 12.0;
}

#ifdef CLASSIC
vec3 sky_color(vec3 dir) {
    float h = clamp(dir.y, -0.2, 1.0);
    vec3 c = mix(u_sky_horizon, u_sky_zenith, pow(max(h, 0.0), 0.6));
    float sun = max(dot(normalize(dir), u_sun_dir), 0.0);
    c += u_sun_color * (0.10 * pow(sun, 8.0) + 0.6 * pow(sun, 400.0));
    return c;
}

vec3 to_srgb(vec3 c) {
    c = c / (1.0 + 0.15 * c);   // a gentle shoulder, no clipping of the sunlit highlights
    return pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2));
}

vec3 apply_fog(vec3 c, vec3 world) {
    float d = length(world - u_eye);
    float f = smoothstep(u_fog_start, u_fog_end, d);
    return mix(c, u_sky_horizon, f);
}
#else
// The sky's radiance seen along dir (unit), without the sun's disc. The air mass grows
// toward the horizon, so the zenith's blue pales into a whiter haze there (the horizon
// colour); single scattering by haze (Mie, Henyey-Greenstein g = 0.76) brightens the sky
// around the sun, most of all low down where the path through the haze is longest.
vec3 sky_radiance(vec3 dir) {
    float h = max(dir.y, 0.0);
    float air = (1.0 - h) * (1.0 - h) * (1.0 - h);
    vec3 c = mix(u_sky_zenith, u_sky_horizon, air);
    float mu = dot(dir, u_sun_dir);
    c *= 0.85 + 0.15 * mu * mu;                              // Rayleigh phase, 1 + mu^2
    const float g = 0.76;
    float q = 1.0 + g * g - 2.0 * g * mu;
    float hg = (1.0 - g * g) / (12.566371 * q * sqrt(q));
    c += u_sun_color * hg * (0.10 + 0.12 * air);
    if (dir.y < 0.0)  // below the horizon without a ground: darker, toward the ground
        c = mix(c, u_ground_color * 2.0, smoothstep(0.0, -0.25, dir.y));
    return c;
}

// The sky with the sun's disc (edge over a pixel-ish width, limb a little darker).
vec3 sky_color(vec3 dir) {
    vec3 c = sky_radiance(dir);
    float mu = dot(dir, u_sun_dir);
    float edge = (1.0 - u_sun_cos) * 0.25;
    float disc = smoothstep(u_sun_cos - edge, u_sun_cos + edge, mu);
    float limb = 0.6 + 0.4 * clamp((mu - u_sun_cos) / (1.0 - u_sun_cos), 0.0, 1.0);
    return c + u_sun_color * 40.0 * disc * limb;
}

// Filmic tone mapping: Narkowicz's (2015) fit of the ACES RRT + ODT, on exposed linear
// RGB; then the exact sRGB encoding (IEC 61966-2-1: linear toe, 2.4 power), and a dither
// of half an 8-bit step against banding in the sky's gradient.
vec3 aces_fitted(vec3 x) {
    return clamp(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

vec3 srgb_encode(vec3 c) {
    vec3 lo = 12.92 * c;
    vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, step(vec3(0.0031308), c));
}

vec3 to_srgb(vec3 c) {
    return srgb_encode(aces_fitted(c * u_exposure)) + (ign() - 0.5) / 255.0;
}

// Aerial perspective: extinction exp(-sigma d) over the distance in metres, and light
// scattered in toward the eye, the colour of the sky at the horizon in that direction.
vec3 apply_fog(vec3 c, vec3 world) {
    vec3 d = world - u_eye;
    float dist = length(d);
    vec3 flat_dir = normalize(vec3(d.x, 0.0, d.z) + vec3(0.0, 1e-6, 0.0));
    float T = exp(-u_fog_density * dist);
    return c * T + sky_radiance(flat_dir) * (1.0 - T);
}

// Hemispherical sky light plus the ground's bounce, for a unit normal.
vec3 ambient(vec3 n) {
    return mix(u_amb_ground, u_amb_sky, 0.5 + 0.5 * n.y);
}
#endif
