"""The GA over ROS: ``workers`` namespaces /w0, /w1, ... each holding a lockstep sim_node and a
cpg_node, and ga_node running the experiment over them; the launch ends when ga_node exits (the run
is complete, or it failed). Started again on the same output_dir it resumes.

    ros2 launch nao_cpg ga.launch.py [workers:=2] [ga_params:=my_ga.yaml] [output_dir:=ga]
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def _graph(context):
    share = FindPackageShare("nao_cpg")
    n = int(LaunchConfiguration("workers").perform(context))
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {n}")
    names = [f"/w{k}" for k in range(n)]
    actions = []
    for ns in names:
        actions.append(Node(package="nao_cpg", executable="sim_node", namespace=ns, output="log",
                            parameters=[PathJoinSubstitution([share, "config", "sim_node.yaml"]),
                                        {"lockstep": True, "real_time_factor": 0.0, "lockstep_timeout_s": 10.0}]))
        actions.append(Node(package="nao_cpg", executable="cpg_node", namespace=ns, output="log",
                            parameters=[PathJoinSubstitution([share, "config", "cpg_node.yaml"]),
                                        {"use_sim_time": False, "model_file": f"{ns.strip('/')}_cpg.yaml",
                                         "teach_bag": LaunchConfiguration("teach_bag")}]))
    ga = Node(package="nao_cpg", executable="ga_node", output="screen",
              parameters=[LaunchConfiguration("ga_params"), {"workers": names,
                                                            "output_dir": LaunchConfiguration("output_dir")}])
    return actions + [ga, RegisterEventHandler(OnProcessExit(target_action=ga, on_exit=[
        EmitEvent(event=Shutdown(reason="ga_node exited"))]))]


def generate_launch_description():
    share = FindPackageShare("nao_cpg")
    return LaunchDescription([
        DeclareLaunchArgument("workers", default_value="2", description="worker namespaces /w0, /w1, ..."),
        DeclareLaunchArgument("ga_params", default_value=PathJoinSubstitution([share, "config", "ga_node.yaml"]),
                              description="ga_node's parameter file (the experiment)"),
        DeclareLaunchArgument("output_dir", default_value="ga", description="log, checkpoint, best params"),
        DeclareLaunchArgument("teach_bag", default_value="", description="'' = the shipped reference walk"),
        OpaqueFunction(function=_graph),
    ])
