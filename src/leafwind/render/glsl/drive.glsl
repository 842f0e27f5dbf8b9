// The drives' mix (ChannelDrive.__call__): own channel, common channel, gust field.
// After noise.glsl.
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

