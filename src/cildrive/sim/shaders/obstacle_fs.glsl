in vec3 v_rgb;
out vec4 f_colour;

void main() {
    f_colour = vec4(v_rgb, 1.0);
}
