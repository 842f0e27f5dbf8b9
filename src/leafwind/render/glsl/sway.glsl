// Rotations and branch sway (BranchPoser): twig_pose. After drive.glsl.

// (sin a, cos a) to float precision: a GPU may evaluate the built-ins to 2^-11 only
// (Vulkan's bound, which SwiftShader meets and no more: 2e-4 of a metre at a metre's
// reach). Quadrant reduction by pi/2 in two parts, Taylor terms to r^10 on |r| <= pi/4.
vec2 sin_cos(float a) {
    float k = floor(a * 0.63661977 + 0.5);
    float r = (a - k * 1.5707964) + k * 4.3711388e-8;
    float r2 = r * r;
    float s = r + r * r2 * (-0.16666667 + r2 * (8.3333333e-3 + r2 * (-1.9841270e-4
              + r2 * 2.7557319e-6)));
    float c = 1.0 + r2 * (-0.5 + r2 * (4.1666667e-2 + r2 * (-1.3888889e-3
              + r2 * (2.4801587e-5 - r2 * 2.7557319e-7))));
    int q = int(k) & 3;
    return q == 0 ? vec2(s, c) : q == 1 ? vec2(c, -s) : q == 2 ? vec2(-s, -c) : vec2(-c, s);
}

mat3 rot_x(float a) { vec2 sc = sin_cos(a); float c = sc.y, s = sc.x;
                      return mat3(1, 0, 0, 0, c, s, 0, -s, c); }
mat3 rot_y(float a) { vec2 sc = sin_cos(a); float c = sc.y, s = sc.x;
                      return mat3(c, 0, -s, 0, 1, 0, s, 0, c); }
mat3 rot_z(float a) { vec2 sc = sin_cos(a); float c = sc.y, s = sc.x;
                      return mat3(c, s, 0, -s, c, 0, 0, 0, 1); }

mat4 rows_to_mat(vec4 r0, vec4 r1, vec4 r2) {
    return transpose(mat4(r0, r1, r2, vec4(0, 0, 0, 1)));
}

// RGBA32F: world poses of the non-leaf-bearing branches, 4 texels (columns) a branch,
// as many branches a row as the width holds (4 x B natively; wrapped on a 2048-texel GPU).
uniform sampler2D u_struct;

mat4 struct_pose(float index) {
    if (index < 0.0) return mat4(1.0);
    int b = int(index + 0.5);
    int per = textureSize(u_struct, 0).x / 4;
    ivec2 at = ivec2(4 * (b % per), b / per);
    return mat4(texelFetch(u_struct, at, 0), texelFetch(u_struct, at + ivec2(1, 0), 0),
                texelFetch(u_struct, at + ivec2(2, 0), 0),
                texelFetch(u_struct, at + ivec2(3, 0), 0));
}

#ifdef LIVE
// The web page's live wind (docs/web.md): ratios to the exported wind, set in JS from
// motion/wind.py's formulas; (1, v0, v0, 1) and zero direction change leave it exact.
uniform vec4 u_live_branch;  // f(v)/f(v0), v, v0, (v0/v) the gust delays' scale
uniform vec3 u_live_dir;     // (new - exported) wind direction over v, per metre

// onset_factor(v, d): how much of its sway a stem of base diameter d shows (onset_speed:
// 4.5 m/s at 4 mm, 15.5 m/s at 18 cm, a power law between).
float live_onset(float v, float d) {
    float von = 4.5 * pow(max(d, 1e-6) / 0.004, 0.32489422);
    return min(1.0, (v / von) * (v / von));
}

// A branch's sway amplitudes and gust delays in the live wind; st = (stem diameter,
// share, 0, 0), p = its base (world, m).
void live_branch(inout vec4 tw, inout vec4 toff, vec4 st, vec3 p) {
    float o0 = live_onset(u_live_branch.z, st.x);
    float r = o0 > 0.0 ? u_live_branch.x * live_onset(u_live_branch.y, st.x) / o0 : 1.0;
    tw.xy = min(tw.xy * r, vec2(0.35, 0.21) * st.y);
    toff.zw = toff.zw * u_live_branch.w + dot(p, u_live_dir);
}
#endif

// rest_b . R_Y(phiY) . R_X(phiX): a branch in its parent's frame.
mat4 branch_local(vec4 r0, vec4 r1, vec4 r2, vec4 tw, vec4 toff, vec2 gpos) {
    float nx = drive(tw.z, toff.x, toff.z, u_twig_common.x, u_twig_cw.x, u_twig_gust.x,
                     u_twig_gw.x, u_twig_gk.x, gpos);
    float ny = drive(tw.w, toff.y, toff.w, u_twig_common.y, u_twig_cw.y, u_twig_gust.y,
                     u_twig_gw.y, u_twig_gk.y, gpos);
    return rows_to_mat(r0, r1, r2) * mat4(rot_y(tw.y * ny) * rot_x(tw.x * nx));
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
