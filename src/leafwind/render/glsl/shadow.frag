in vec2 v_uv;
uniform sampler2D u_tex;
uniform int u_part;
void main() {
    if (u_part == 0 && texture(u_tex, v_uv).a < 0.5) discard;
}
