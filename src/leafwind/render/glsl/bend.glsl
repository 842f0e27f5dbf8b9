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
