# The people in one colour image and what the robot makes of them.

# The colour image's stamp and frame.
std_msgs/Header header
socialteach_msgs/Person[] people

# The teacher: index into people, -1 when not found.
int32 teacher
# How the teacher was found: "recognised" (by face), "tracked" (followed since), "" when not.
string teacher_found
# The face-recognition score of the teacher's last recognised face (0 when not found).
float64 teacher_score
# The teacher's eye-contact probability (NaN without a usable face), whether the robot sees
# eye contact (after its majority vote), and for how long, seconds (0 when none).
float64 eye_contact_probability
bool eye_contact
float64 eye_contact_s
# The hand the teacher looks towards ("left", "right", "" when none) and the confidence in it.
string hand
float64 hand_confidence
# The state machine's state after this frame.
string state
