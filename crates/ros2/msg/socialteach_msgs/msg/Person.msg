# One person as socialteach perceives them: OpenPose's BODY_25 and face-70 keypoints, in the
# colour image's pixels, each with its confidence (0: not seen).

# BODY_25, in OpenPose's order (Nose, Neck, RShoulder, ...): 25 each.
float32[] body_x
float32[] body_y
float32[] body_confidence
# Face-70 (68 landmarks and the two pupils): 70 each, or empty when no face was found.
float32[] face_x
float32[] face_y
float32[] face_confidence
# The person's track: the same number from frame to frame while perception follows them;
# -1 when frames are perceived one by one.
int32 id
