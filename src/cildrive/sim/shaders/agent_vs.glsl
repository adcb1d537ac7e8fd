// Moving agents: each agent's solid in its own frame, placed at that agent's pose in this
// camera's episode (a texel of u_agent_poses per agent and camera), and lit like obstacles.
in vec3 a_position;  // agent frame [m]: x forward, y left, z up
in vec3 a_normal;    // face normal, agent frame
in vec3 a_colour;    // linear albedo
in vec3 a_seed;      // per agent, uniform in [0, 1)
in float a_agent;    // the agent's index
in float a_camera;   // per instance: the camera (tile) index
uniform sampler2D u_agent_poses;  // texel (agent, camera): x, y [m], cos yaw, sin yaw
out vec3 v_rgb;

void main() {
    int cam = int(a_camera);
    vec4 p = texelFetch(u_agent_poses, ivec2(int(a_agent), cam), 0);
    mat2 rot = mat2(p.z, p.w, -p.w, p.z);  // columns: the agent's x and y axes
    vec3 world = vec3(p.xy + rot * a_position.xy, a_position.z);
    vec3 normal = vec3(rot * a_normal.xy, a_normal.z);
    vec3 jitter = 1.0 + u_jitter[cam].w * (2.0 * fract(a_seed + u_jitter[cam].xyz) - 1.0);
    float sun = max(dot(normal, u_sun_dir[cam].xyz), 0.0);
    vec3 light = u_ambient_rgb[cam].rgb + u_sun_rgb[cam].rgb * sun;
    v_rgb = sqrt(clamp(a_colour * jitter * light, 0.0, 1.0));
    gl_Position = to_layer(u_view_proj[cam] * vec4(world, 1.0), cam);
}
