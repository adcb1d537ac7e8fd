// The sky: one quad per camera in its own NDC, from just below the horizon to the top.
in vec3 a_sky;  // x, y: camera NDC; z: 0 at the horizon, 1 at the top of the image
out vec3 v_rgb;

void main() {
    int cam = gl_InstanceID;
    v_rgb = mix(u_sky_horizon[cam].rgb, u_sky_top[cam].rgb, a_sky.z);
    gl_Position = to_layer(vec4(a_sky.xy, 1.0, 1.0), cam);  // at depth 1, behind everything
}
