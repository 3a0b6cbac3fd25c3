# The learner's Q-network for Ape-X actors (transient local: a late actor gets the newest).
std_msgs/Header header
# Increases with every publication; actors tag their transitions with it.
uint32 version
# Gradient steps the learner had taken, and the ones it still owes for the data it has
# (actors pause while that backlog is above their limit, so they do not run ahead of it).
uint64 updates
uint64 backlog
# The network's parameters in libtorch's variable order: `names[i]` has shape
# `shapes[offsets..]` (`ranks[i]` dimensions) and its values come next in `values`.
string[] names
uint8[] ranks
int64[] shapes
float32[] values
