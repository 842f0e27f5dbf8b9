// The noise channels: tables, lookup and monotone cubic interpolation
// (leafwind.noise.loop_interp). Needs nothing before it.
uniform sampler2D u_noise;   // RG32F: (value, Fritsch-Carlson slope); row = channel
uniform sampler2D u_chan;    // RGBA32F, width = channels: (S, cycle, phase, 0)
uniform float u_time;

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

