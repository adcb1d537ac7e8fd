// Obstacles: faces with their own normals (flat lighting) lit by the sun and the ambient
// light of their camera.
// One indirect draw per run of visible obstacles; its base instance picks the camera.
in vec3 a_position;  // world [m]
in vec3 a_normal;    // face normal
in vec3 a_colour;    // linear albedo
in vec3 a_seed;      // per obstacle, uniform in [0, 1)
in float a_camera;   // per instance: the camera (tile) index
out vec3 v_rgb;  // smooth: a face may shade from one colour to another (a car's sides)

void main() {
    int cam = int(a_camera);
    vec3 jitter = 1.0 + u_jitter[cam].w * (2.0 * fract(a_seed + u_jitter[cam].xyz) - 1.0);
    float sun = max(dot(a_normal, u_sun_dir[cam].xyz), 0.0);
    vec3 light = u_ambient_rgb[cam].rgb + u_sun_rgb[cam].rgb * sun;
    v_rgb = sqrt(clamp(a_colour * jitter * light, 0.0, 1.0));
    gl_Position = to_layer(u_view_proj[cam] * vec4(a_position, 1.0), cam);
}
