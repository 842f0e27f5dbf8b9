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
