// The pose pass draws nothing (rasteriser off): this empty stage only completes the
// program where a vertex shader alone does not link (GLSL ES 3.00, WebGL2).
void main() {}
