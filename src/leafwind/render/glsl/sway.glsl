// Rotations and branch sway (BranchPoser): twig_pose. After drive.glsl.
mat3 rot_x(float a) { float c = cos(a), s = sin(a); return mat3(1, 0, 0, 0, c, s, 0, -s, c); }
mat3 rot_y(float a) { float c = cos(a), s = sin(a); return mat3(c, 0, -s, 0, 1, 0, s, 0, c); }
mat3 rot_z(float a) { float c = cos(a), s = sin(a); return mat3(c, s, 0, -s, c, 0, 0, 0, 1); }

mat4 rows_to_mat(vec4 r0, vec4 r1, vec4 r2) {
    return transpose(mat4(r0, r1, r2, vec4(0, 0, 0, 1)));
}

uniform sampler2D u_struct;  // RGBA32F, 4 x B: world poses of non-leaf-bearing branches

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
