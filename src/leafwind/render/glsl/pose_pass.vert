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
