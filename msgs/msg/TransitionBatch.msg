# Transitions from one Ape-X actor (`learner actor`) for the learner's prioritized replay.
# Row i of every per-transition array belongs to transition i; observations are stored
# row-major, `observation_dim` values a row.
std_msgs/Header header
# Who sent it (`actor_<index>`), and the version of the weights its actions came from
# (0: the actor's own initial weights, before any arrived).
string actor
uint32 weights_version
# Environment steps the actor took since its previous batch (the learner's budget counts them).
uint32 env_steps
uint32 observation_dim
float32[] observations
int32[] actions
# The n-step return R = sum_k gamma^k r_k, and k (the steps it spans, for gamma^k).
float32[] rewards
uint8[] steps
float32[] next_observations
# A real end (goal, collision): no bootstrap from the next observation.
bool[] terminals
# Initial priorities |delta| computed by the actor with its copy of the weights.
float32[] priorities
# Episodes the actor finished since its previous batch: return, steps, and outcome
# (0 goal, 1 collision, 2 timeout).
float32[] episode_returns
uint32[] episode_steps
uint8[] episode_outcomes
