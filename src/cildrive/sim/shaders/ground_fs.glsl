in vec2 v_uv;
flat in vec4 v_ground;
uniform sampler2D u_texture;  // rgb: display-encoded albedo, a: 0.5 + extra noise / 2
out vec4 f_colour;

void main() {
    vec4 t = texture(u_texture, v_uv);
    f_colour = vec4(t.rgb * v_ground.rgb * (1.0 + v_ground.a * (2.0 * t.a - 1.0)), 1.0);
}
