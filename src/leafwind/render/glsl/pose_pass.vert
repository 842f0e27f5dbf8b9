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
#ifdef LIVE
in vec4 i_lpos;    // the petiole base at rest (world, m): the live gust delay
uniform vec4 u_live_leaf;     // W and D scale, W cap (pi/2), flutter P, Q, B scale
uniform float u_live_curl;    // flutter C scale
#endif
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
#elif defined(PART_STRUCT)
// The structural branches (no leaf on them): one vertex each (gl_VertexID, its row in
// PackedRig.struct_index), walking its chain of structural parents to the root.
// u_struct_rec: RGBA32F, STRUCT_TEXELS texels a branch (PackedRig.struct_records), as many
// branches a row as the width holds.
uniform sampler2D u_struct_rec;
out vec4 tf_c0; out vec4 tf_c1; out vec4 tf_c2; out vec4 tf_c3;   // branch (unscaled)
#define STRUCT_TEXELS 8
#define STRUCT_MAX_DEPTH 256

vec4 struct_rec(int b, int k) {
    int per = textureSize(u_struct_rec, 0).x / STRUCT_TEXELS;
    return texelFetch(u_struct_rec, ivec2(STRUCT_TEXELS * (b % per) + k, b / per), 0);
}
#else
in vec4 i_tr0; in vec4 i_tr1; in vec4 i_tr2;
in vec4 i_tw;
in vec4 i_toff;
in vec4 i_size;    // base radius, length, top/base ratio, parent
in vec2 i_gust;    // place in the gust field: lattice node, fraction to the next
#ifdef LIVE
in vec4 i_stem;    // the stem's base diameter, its sway share; 0, 0
in vec4 i_spos;    // the stem's base at rest (world, m): the live gust delay
#endif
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
    vec4 amp = i_amp;
    vec4 disp = i_disp;
    vec4 off = i_off;
#ifdef LIVE
    amp.xyz = min(amp.xyz * u_live_leaf.x, vec3(u_live_leaf.z));
    disp.xy *= u_live_leaf.y;
    off.w = off.w * u_live_branch.w + dot(i_lpos.xyz, u_live_dir);
#endif
    float nx = drive(i_chan.x, off.x, off.w, u_leaf_common.x, u_leaf_cw.x,
                     u_leaf_gust.x, u_leaf_gw.x, u_leaf_gk.x, i_gust);
    float ny = drive(i_chan.y, off.y, off.w, u_leaf_common.y, u_leaf_cw.y,
                     u_leaf_gust.y, u_leaf_gw.y, u_leaf_gk.y, i_gust);
    float nr = drive(i_chan.z, off.z, off.w, u_leaf_common.z, u_leaf_cw.z,
                     u_leaf_gust.z, u_leaf_gw.z, u_leaf_gk.z, i_gust);
    float tx = amp.x * nx;
    float ty = amp.y * ny;
    float tr = amp.z * nr + amp.w * tx;                           // (13)
    mat4 local = mat4(rot_y(ty) * rot_x(tx) * rot_z(tr));        // (9), (10)
    local[3] = vec4(disp.x * nx, disp.y * ny, 0.0, 1.0);          // (11), (12)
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
    vec4 famp = i_famp;
#ifdef LIVE
    famp.xyz = min(famp.xyz * u_live_leaf.w, vec3(0.7853982));  // flutter.ANGLE_CAP
    famp.w = min(famp.w * u_live_curl, 3.1415927);
#endif
    float chi = famp.x * flutter_band(i_fchan.x, u_time + i_foff.x);
    float psi = famp.y * flutter_band(i_fchan.y, u_time + i_foff.y);
    mat4 F = mat4(rot_x(chi) * rot_z(psi));
    vec2 sc = sin_cos(chi);
    F[3] = vec4(0.0, sc.x * i_fchan.w, i_fchan.w * (1.0 - sc.y), 1.0);
    M = base * local * F * scale;
    tf_bend = vec4(-famp.z * flutter_band(i_fchan.x, u_time - u_flutter_lag + i_foff.x),
                   famp.w * (0.5 + 0.5 * chan_eval(i_fchan.z, u_time + i_foff.z)),
                   0.0, 0.0);
#endif
#elif defined(PART_STRUCT)
    // branch_b = branch_parent . rest_b . sway_b, composed from the branch up to its root.
    mat4 M = mat4(1.0);
    int b = gl_VertexID;
    for (int d = 0; d < STRUCT_MAX_DEPTH && b >= 0; ++d) {
        vec4 tw = struct_rec(b, 3);
        vec4 toff = struct_rec(b, 4);
        vec4 gp = struct_rec(b, 5);   // gust node, fraction; parent's row (-1: root)
#ifdef LIVE
        live_branch(tw, toff, struct_rec(b, 6), struct_rec(b, 7).xyz);
#endif
        M = branch_local(struct_rec(b, 0), struct_rec(b, 1), struct_rec(b, 2), tw, toff,
                         gp.xy) * M;
        b = int(floor(gp.z + 0.5));
    }
#else
    vec4 tw = i_tw;
    vec4 toff = i_toff;
#ifdef LIVE
    live_branch(tw, toff, i_stem, i_spos.xyz);
#endif
    mat4 M = twig_pose(i_size.w, i_tr0, i_tr1, i_tr2, tw, toff, i_gust);
#endif
    tf_c0 = M[0]; tf_c1 = M[1]; tf_c2 = M[2]; tf_c3 = M[3];
    gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
}
