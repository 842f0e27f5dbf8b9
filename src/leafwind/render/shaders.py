"""GLSL sources.

- ``VERTEX``: every draw. Instanced meshes with a world matrix per instance (``i_model``)
  and, for tubes, a size; ``SHADOW`` renders depth from the sun only. The matrices come
  from the CPU (``motion="cpu"``: the motion module's poses, uploaded each frame) or from
  the pose pass.
- ``BEND_GLSL`` (before ``VERTEX``): :func:`leafwind.motion.bend_lamina`, the blade's
  deformation per vertex, from the leaf's (bend, curl) in ``i_bend``.
- ``POSE_VERTEX`` (after ``MOTION_GLSL``): GPU motion. One vertex per leaf-bearing twig
  (``PART_TWIG``: its sway, first) or per leaf (``PART_LEAF``: eqs. 9-13 on its twig's
  matrix from the twig pass, lamina and petiole matrices), evaluated from the noise
  tables with the same monotone cubic interpolation as :func:`leafwind.noise.loop_interp`,
  captured by transform feedback once per frame. The draws then cost what a static
  scene costs: the motion is evaluated once per leaf and twig, not once per vertex in
  every pass.
"""

from __future__ import annotations

__all__ = ["BEND_GLSL", "FRAGMENT", "MOTION_GLSL", "POSE_VERTEX", "SHADOW_FRAGMENT",
           "SKY_FRAGMENT", "SKY_VERTEX", "VERTEX", "defines"]

MOTION_GLSL = """
uniform sampler2D u_noise;   // RG32F: (value, Fritsch-Carlson slope); row = channel
uniform sampler2D u_chan;    // RGBA32F, width = channels: (S, cycle, phase, 0)
uniform sampler2D u_struct;  // RGBA32F, 4 x B: world poses of non-leaf-bearing branches
uniform float u_time;
uniform vec3 u_leaf_common;  // channel row per axis (-1: none)
uniform vec3 u_leaf_cw;      // common weight per axis
uniform vec3 u_leaf_gust;     // first row of the gust lattice per axis (-1: none)
uniform vec3 u_leaf_gw;
uniform vec3 u_leaf_gk;       // nodes in the gust lattice per axis
uniform vec2 u_twig_common;
uniform vec2 u_twig_cw;
uniform vec2 u_twig_gust;
uniform vec2 u_twig_gw;
uniform vec2 u_twig_gk;

// The viewer's cross-fade after a parameter change: the previous tables, weighted by
// u_prev_weight (0, the default, leaves the motion exactly as it was).
uniform sampler2D u_noise_prev;
uniform sampler2D u_chan_prev;
uniform float u_prev_weight;

// Channel row c's segment at t: its two samples i0, i1 and the fraction f between them.
void chan_segment(sampler2D u_chan, int c, float t, out int i0, out int i1, out float f) {
    vec4 info = texelFetch(u_chan, ivec2(c, 0), 0);
    float S = info.x;
    float pos = mod((t + info.z) * (S / info.y), S);
    float i0f = floor(pos);
    f = pos - i0f;
    int n = int(S + 0.5);
    i0 = int(i0f);
    if (i0 >= n) i0 = 0;
    i1 = i0 + 1;
    if (i1 == n) i1 = 0;
}

float chan_cubic(sampler2D u_noise, int c, int i0, int i1, float f) {
    vec2 a = texelFetch(u_noise, ivec2(i0, c), 0).rg;
    vec2 b = texelFetch(u_noise, ivec2(i1, c), 0).rg;
    float f2 = f * f;
    float f3 = f2 * f;
    float r = (2.0 * f3 - 3.0 * f2 + 1.0) * a.x + (f3 - 2.0 * f2 + f) * a.y
            + (3.0 * f2 - 2.0 * f3) * b.x + (f3 - f2) * b.y;
    return clamp(r, min(a.x, b.x), max(a.x, b.x));
}

float chan_eval_in(sampler2D u_noise, sampler2D u_chan, float row, float t) {
    int c = int(row + 0.5);
    int i0, i1;
    float f;
    chan_segment(u_chan, c, t, i0, i1, f);
    return chan_cubic(u_noise, c, i0, i1, f);
}

float chan_eval(float row, float t) {
    float r = chan_eval_in(u_noise, u_chan, row, t);
    if (u_prev_weight > 0.0)
        r = mix(r, chan_eval_in(u_noise_prev, u_chan_prev, row, t), u_prev_weight);
    return r;
}

// Two lattice nodes (rows alike in size, rate and phase) read at one segment.
float gust_pair_in(sampler2D u_noise, sampler2D u_chan, int c0, int c1, float w, float t) {
    int i0, i1;
    float f;
    chan_segment(u_chan, c0, t, i0, i1, f);
    return (1.0 - w) * chan_cubic(u_noise, c0, i0, i1, f)
         + w * chan_cubic(u_noise, c1, i0, i1, f);
}

// ChannelDrive.gust_values: the gust field between lattice nodes g.x and g.x + 1 (of k,
// rows from `row`), at fraction g.y.
float gust_field(float row, float k, vec2 g, float t) {
    if (g.y <= 0.0) return chan_eval(row + g.x, t);
    int c0 = int(row + g.x + 0.5);
    int c1 = int(row + mod(g.x + 1.0, k) + 0.5);
    float r = gust_pair_in(u_noise, u_chan, c0, c1, g.y, t);
    if (u_prev_weight > 0.0)
        r = mix(r, gust_pair_in(u_noise_prev, u_chan_prev, c0, c1, g.y, t), u_prev_weight);
    return r;
}

// ChannelDrive.__call__: own, then the common mix, then the gust mix.
float drive(float row, float offset, float delay, float com, float cw, float gust,
            float gw, float gk, vec2 gpos) {
    float n = chan_eval(row, u_time + offset);
    if (cw > 0.0) n = n * (1.0 - cw) + cw * chan_eval(com, u_time);
    if (gw > 0.0) n = n * (1.0 - gw) + gw * gust_field(gust, gk, gpos, u_time - delay);
    return n;
}

mat3 rot_x(float a) { float c = cos(a), s = sin(a); return mat3(1, 0, 0, 0, c, s, 0, -s, c); }
mat3 rot_y(float a) { float c = cos(a), s = sin(a); return mat3(c, 0, -s, 0, 1, 0, s, 0, c); }
mat3 rot_z(float a) { float c = cos(a), s = sin(a); return mat3(c, s, 0, -s, c, 0, 0, 0, 1); }

mat4 rows_to_mat(vec4 r0, vec4 r1, vec4 r2) {
    return transpose(mat4(r0, r1, r2, vec4(0, 0, 0, 1)));
}

mat4 struct_pose(float index) {
    if (index < 0.0) return mat4(1.0);
    int b = int(index + 0.5);
    return mat4(texelFetch(u_struct, ivec2(0, b), 0), texelFetch(u_struct, ivec2(1, b), 0),
                texelFetch(u_struct, ivec2(2, b), 0), texelFetch(u_struct, ivec2(3, b), 0));
}

// branch_b(t) = parent(t) . rest_b . R_Y(phiY) . R_X(phiX)
mat4 twig_pose(float parent, vec4 r0, vec4 r1, vec4 r2, vec4 tw, vec4 toff, vec2 gpos) {
    float nx = drive(tw.z, toff.x, toff.z, u_twig_common.x, u_twig_cw.x, u_twig_gust.x,
                     u_twig_gw.x, u_twig_gk.x, gpos);
    float ny = drive(tw.w, toff.y, toff.w, u_twig_common.y, u_twig_cw.y, u_twig_gust.y,
                     u_twig_gw.y, u_twig_gk.y, gpos);
    mat4 sway = mat4(rot_y(tw.y * ny) * rot_x(tw.x * nx));
    return struct_pose(parent) * rows_to_mat(r0, r1, r2) * sway;
}
"""

POSE_VERTEX = """
// The pose pass: one vertex per instance (leaf or twig), rasteriser off; the matrices
// are captured by transform feedback into the buffers the draws read as i_model.
#ifdef PART_LEAF
uniform sampler2D u_twig_tex;  // RGBA32F: this frame's twig pass, 4 texels a twig,
uniform int u_twigs_per_row;   // this many twigs a row
in vec4 i_att0; in vec4 i_att1; in vec4 i_att2;   // attachment rows (twig frame)
in vec4 i_amp;     // wx, wy, wr, a
in vec4 i_disp;    // dx, dy, scale, row of the twig in u_twig_tex
in vec4 i_chan;    // channel rows x, y, r; petiole length
in vec4 i_off;     // time offsets x, y, r; gust delay
in vec2 i_gust;    // place in the gust field: lattice node, fraction to the next
out vec4 tf_c0; out vec4 tf_c1; out vec4 tf_c2; out vec4 tf_c3;   // lamina
out vec4 tf_p0; out vec4 tf_p1; out vec4 tf_p2; out vec4 tf_p3;   // petiole
#ifdef FLUTTER
in vec4 i_fchan;   // channel rows pitch, twist, curl; pivot (lamina base, m)
in vec4 i_foff;    // time offsets pitch, twist, curl
in vec4 i_famp;    // amplitudes P, Q, B, C
uniform float u_flutter_lag;
uniform float u_flutter_step;
out vec4 tf_bend;  // (bend, curl, 0, 0): the lamina draws' i_bend

// FlutterSet._band: the channel's increment over u_flutter_step, halved (|.| <= 1).
float flutter_band(float row, float t) {
    return 0.5 * (chan_eval(row, t) - chan_eval(row, t - u_flutter_step));
}
#endif
#else
in vec4 i_tr0; in vec4 i_tr1; in vec4 i_tr2;
in vec4 i_tw;
in vec4 i_toff;
in vec4 i_size;    // base radius, length, top/base ratio, parent
in vec2 i_gust;    // place in the gust field: lattice node, fraction to the next
out vec4 tf_c0; out vec4 tf_c1; out vec4 tf_c2; out vec4 tf_c3;   // twig (unscaled)
#endif

void main() {
#ifdef PART_LEAF
    int tw = int(i_disp.w + 0.5);
    ivec2 at = ivec2(4 * (tw % u_twigs_per_row), tw / u_twigs_per_row);
    mat4 twig = mat4(texelFetch(u_twig_tex, at, 0), texelFetch(u_twig_tex, at + ivec2(1, 0), 0),
                     texelFetch(u_twig_tex, at + ivec2(2, 0), 0),
                     texelFetch(u_twig_tex, at + ivec2(3, 0), 0));
    mat4 base = twig * rows_to_mat(i_att0, i_att1, i_att2);
    float nx = drive(i_chan.x, i_off.x, i_off.w, u_leaf_common.x, u_leaf_cw.x,
                     u_leaf_gust.x, u_leaf_gw.x, u_leaf_gk.x, i_gust);
    float ny = drive(i_chan.y, i_off.y, i_off.w, u_leaf_common.y, u_leaf_cw.y,
                     u_leaf_gust.y, u_leaf_gw.y, u_leaf_gk.y, i_gust);
    float nr = drive(i_chan.z, i_off.z, i_off.w, u_leaf_common.z, u_leaf_cw.z,
                     u_leaf_gust.z, u_leaf_gw.z, u_leaf_gk.z, i_gust);
    float tx = i_amp.x * nx;
    float ty = i_amp.y * ny;
    float tr = i_amp.z * nr + i_amp.w * tx;                       // (13)
    mat4 local = mat4(rot_y(ty) * rot_x(tx) * rot_z(tr));        // (9), (10)
    local[3] = vec4(i_disp.x * nx, i_disp.y * ny, 0.0, 1.0);      // (11), (12)
    float s = i_disp.z;
    mat4 scale = mat4(vec4(s, 0, 0, 0), vec4(0, s, 0, 0), vec4(0, 0, s, 0), vec4(0, 0, 0, 1));
    mat4 M = base * local * scale;
    // mat_petiole_straight(local, petiole_length * scale)
    float ell = i_chan.w * s;
    vec3 end = local[3].xyz + ell * local[2].xyz;
    float len = length(end);
    vec3 z = end / len;
    vec3 x = normalize(local[0].xyz - dot(local[0].xyz, z) * z);
    vec3 y = cross(z, x);
    mat4 P = base * mat4(vec4(x, 0), vec4(y, 0), vec4(z * (len / ell), 0), vec4(0, 0, 0, 1))
        * scale;
    tf_p0 = P[0]; tf_p1 = P[1]; tf_p2 = P[2]; tf_p3 = P[3];
#ifdef FLUTTER
    // leafwind.motion.flutter: F about the lamina base (i_fchan.w), after local.
    float chi = i_famp.x * flutter_band(i_fchan.x, u_time + i_foff.x);
    float psi = i_famp.y * flutter_band(i_fchan.y, u_time + i_foff.y);
    mat4 F = mat4(rot_x(chi) * rot_z(psi));
    F[3] = vec4(0.0, sin(chi) * i_fchan.w, i_fchan.w * (1.0 - cos(chi)), 1.0);
    M = base * local * F * scale;
    tf_bend = vec4(-i_famp.z * flutter_band(i_fchan.x, u_time - u_flutter_lag + i_foff.x),
                   i_famp.w * (0.5 + 0.5 * chan_eval(i_fchan.z, u_time + i_foff.z)),
                   0.0, 0.0);
#endif
#else
    mat4 M = twig_pose(i_size.w, i_tr0, i_tr1, i_tr2, i_tw, i_toff, i_gust);
#endif
    tf_c0 = M[0]; tf_c1 = M[1]; tf_c2 = M[2]; tf_c3 = M[3];
    gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
}
"""

BEND_GLSL = """
float bend_sinc(float a) { return abs(a) < 1e-3 ? 1.0 - a * a / 6.0 : sin(a) / a; }

// leafwind.motion.bend_lamina: curl the section (margins towards +Y, by bc.y at
// |x| = lam.z), then bend the midrib from the base lam.x by bc.x over lam.y; n turns along.
vec3 bend_lamina(vec3 p, vec2 bc, vec3 lam, inout vec3 n) {
    float ax = abs(p.x);
    float sg = p.x < 0.0 ? -1.0 : 1.0;
    float phi = bc.y * ax / lam.z;
    float cp = cos(phi), sp = sin(phi);
    float x1 = sg * ax * bend_sinc(phi) - p.y * sg * sp;
    float y1 = ax * sin(0.5 * phi) * bend_sinc(0.5 * phi) + p.y * cp;
    float d = max(p.z - lam.x, 0.0);
    float al = bc.x * d / lam.y;
    float ca = cos(al), sa = sin(al);
    float zm = lam.x + min(p.z - lam.x, 0.0) + d * bend_sinc(al);
    float ym = d * sin(0.5 * al) * bend_sinc(0.5 * al);
    float s2 = sg * sp;
    vec3 n1 = vec3(n.x * cp - n.y * s2, n.x * s2 + n.y * cp, n.z);
    n = vec3(n1.x, n1.y * ca + n1.z * sa, -n1.y * sa + n1.z * ca);
    return vec3(x1, ym + y1 * ca, zm - y1 * sa);
}
"""

VERTEX = BEND_GLSL + """
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in mat4 i_model;   // CPU matrices, or the pose pass's
in vec4 i_size;    // tubes: base radius, length, top/base ratio; leaves: unused
in vec4 i_bend;    // laminae: (bend, curl) of the blade, when u_bend_on
uniform int u_bend_on;
uniform vec3 u_lamina;  // lamina base along Z, length, half width (mesh units)
uniform mat4 u_viewproj;
uniform mat4 u_light_vp;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_light;
#ifdef CAPTURE
out vec3 tf_model;  // the model-space vertex the draw uses (parity tests)
#endif

mat4 tube_scale(vec4 size) {
    return mat4(vec4(size.x, 0, 0, 0), vec4(0, size.x, 0, 0), vec4(0, 0, size.y, 0),
                vec4(0, 0, 0, 1));
}

void main() {
    vec3 pos = in_pos;
    vec3 nrm = in_normal;
    mat4 M = i_model;
    if (i_size.y > 0.0) {
        M = M * tube_scale(i_size);
        pos.xy *= mix(1.0, i_size.z, clamp(in_pos.z, 0.0, 1.0));
    }
    if (u_bend_on != 0) pos = bend_lamina(pos, i_bend.xy, u_lamina, nrm);
#ifdef CAPTURE
    tf_model = pos;
#endif
    vec4 w = M * vec4(pos, 1.0);
    v_world = w.xyz;
    v_normal = transpose(inverse(mat3(M))) * nrm;
    v_uv = in_uv;
    v_light = u_light_vp * w;
#ifdef SHADOW
    gl_Position = u_light_vp * w;
#else
    gl_Position = u_viewproj * w;
#endif
}
"""

SHADOW_FRAGMENT = """
in vec2 v_uv;
uniform sampler2D u_tex;
uniform int u_part;
void main() {
    if (u_part == 0 && texture(u_tex, v_uv).a < 0.5) discard;
}
"""

# Lighting in linear RGB until the end: tone mapping, then the sRGB encoding, last of all.
# Parts: 0 lamina, 1 petiole, 2 bark (the ground is the sky pass's). ``CLASSIC`` defined:
# the look before the filmic one (Look.classic()), kept for comparison.
LIGHT_GLSL = """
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
"""

FRAGMENT = LIGHT_GLSL + """
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_light;
uniform sampler2D u_tex;        // upper (adaxial) side
uniform sampler2D u_tex_lower;  // lower (abaxial) side, when u_two_sided
uniform int u_two_sided;
uniform int u_part;
uniform vec3 u_color;
#ifndef CLASSIC
uniform vec3 u_leaf_trans;      // sunlight through the lamina, x albedo
#endif
out vec4 f_color;

void main() {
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
"""

SKY_VERTEX = """
out vec2 v_ndc;
void main() {
    vec2 p = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
    v_ndc = p;
    gl_Position = vec4(p, 1.0, 1.0);
}
"""

SKY_FRAGMENT = LIGHT_GLSL + """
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
"""


def defines(*names: str) -> str:
    """The ``#version`` line and ``#define`` s to put before a source."""
    lines = ["#version 330 core"] + [f"#define {n}" for n in names]
    return "\n".join(lines) + "\n"
