# nav2_msgs/msg/SpeedLimit: percentage true, speed_limit is percent of the robot's top
# speed; false, it is in m/s. 0.0 lifts the limit.
std_msgs/Header header
bool percentage
float64 speed_limit
