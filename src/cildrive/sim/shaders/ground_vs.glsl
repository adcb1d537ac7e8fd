// The ground plane z = 0, as a fixed mesh in the camera's own frame: the camera has no
// roll and a fixed height and pitch, so the ground's image positions never change, only
// the world point (and texture coordinate) each vertex sees. Small rows from the image
// bottom to the horizon need no clipping (clipping huge triangles costs precision); no
// depth write (nothing above the ground can be hidden by it) at depth 1, tested with <=
// after the obstacles, so that the pixels they cover are not shaded again.
in vec4 a_clip;   // the vertex in camera clip space
in vec2 a_local;  // the ground point it sees: ahead, to the left of the camera [m]
uniform vec4 u_uv;  // xy: 1 / texture size [1/m], zw: -origin / size
out vec2 v_uv;
flat out vec4 v_ground;

void main() {
    int cam = gl_InstanceID;
    vec4 eye = u_eye[cam];
    vec2 world = eye.xy + vec2(eye.z * a_local.x - eye.w * a_local.y,
                               eye.w * a_local.x + eye.z * a_local.y);
    v_uv = world * u_uv.xy + u_uv.zw;
    v_ground = u_ground[cam];
    gl_Position = to_layer(a_clip, cam);
}
