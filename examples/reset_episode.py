"""Start episodes in sim_stub from rclpy: a seeded random one, then a given one.

    python examples/reset_episode.py          # with sim_stub running on the same ROS_DOMAIN_ID
"""
import rclpy
from geometry_msgs.msg import Point, Pose, Quaternion
from pernav_msgs.srv import ResetEpisode

rclpy.init()
node = rclpy.create_node("reset_client")
client = node.create_client(ResetEpisode, "/sim_stub/reset_episode")
if not client.wait_for_service(timeout_sec=10.0):
    raise SystemExit("no /sim_stub/reset_episode: is sim_stub running on this ROS_DOMAIN_ID?")


def call(request):
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    return future.result()


seeded = call(ResetEpisode.Request(random=True, use_seed=True, seed=42))
print(f"episode {seeded.episode}: start ({seeded.start.position.x:.2f}, {seeded.start.position.y:.2f}), "
      f"goal ({seeded.goal.x:.2f}, {seeded.goal.y:.2f})")
given = call(ResetEpisode.Request(random=False, goal=Point(x=2.5, y=-2.5),
                                  start=Pose(position=Point(x=-2.5, y=2.5), orientation=Quaternion(w=1.0))))
print(f"episode {given.episode}: success={given.success} {given.message}")
node.destroy_node()
rclpy.shutdown()
