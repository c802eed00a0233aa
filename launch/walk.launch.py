"""sim_node + walk_node (the reference walk, ALMotion's moveTo/move): send it a goal with
`ros2 topic pub --once /move_to geometry_msgs/msg/Pose2D "{x: 1.0}"` or RViz's 2D Goal Pose.

    ros2 launch nao_cpg walk.launch.py [lockstep:=true] [rviz:=true]
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare("nao_cpg")
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value=""),
        DeclareLaunchArgument("lockstep", default_value="false"),
        DeclareLaunchArgument("use_sim_time", default_value="true", description="walk_node's clock: the sim's"),
        DeclareLaunchArgument("rviz", default_value="false"),
        DeclareLaunchArgument("walk_params", default_value=PathJoinSubstitution([share, "config", "walk_node.yaml"]),
                              description="walk_node's parameter file"),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, "launch", "sim.launch.py"])),
            launch_arguments={n: LaunchConfiguration(n) for n in ("namespace", "lockstep", "rviz")}.items()),
        Node(package="nao_cpg", executable="walk_node", namespace=LaunchConfiguration("namespace"), output="screen",
             parameters=[LaunchConfiguration("walk_params"), {"use_sim_time": LaunchConfiguration("use_sim_time")}]),
    ])
