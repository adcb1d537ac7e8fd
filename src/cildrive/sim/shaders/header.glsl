// Shared by every camera vertex shader (after "#version", the layer extension and
// "#define CAMERAS n"): the per-camera uniform blocks, and the placement of a camera's
// primitives in its own layer of the framebuffer.

layout(std140) uniform Frame {
    mat4 u_view_proj[CAMERAS];  // world -> camera clip space
    vec4 u_eye[CAMERAS];        // camera position x, y [m], cos and sin of its yaw
};

layout(std140) uniform Looks {
    vec4 u_sun_dir[CAMERAS];      // xyz: unit vector towards the sun (world)
    vec4 u_sun_rgb[CAMERAS];      // linear
    vec4 u_ambient_rgb[CAMERAS];  // linear
    vec4 u_ground[CAMERAS];       // rgb: light on the ground (display-encoded), a: noise mix
    vec4 u_sky_top[CAMERAS];      // display-encoded
    vec4 u_sky_horizon[CAMERAS];  // display-encoded
    vec4 u_jitter[CAMERAS];       // xyz: pattern phase, w: relative amplitude
};

// Camera k draws into layer k, upside down: reading the layers back gives rows top first.
vec4 to_layer(vec4 clip, int cam) {
    gl_Layer = cam;
    return vec4(clip.x, -clip.y, clip.z, clip.w);
}
