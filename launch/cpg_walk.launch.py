"""sim_node + cpg_node walking by itself: cpg_node learns the CPG from teach_bag (the shipped reference
walk by default) into model_file unless that file exists, then walks at once; steer it with cmd_vel
once model_file is calibrated (`nao-cpg calibrate`).

    ros2 launch nao_cpg cpg_walk.launch.py [model_file:=cpg.yaml] [lockstep:=true] [rviz:=true]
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
        DeclareLaunchArgument("rviz", default_value="false"),
        DeclareLaunchArgument("model_file", default_value="cpg.yaml",
                              description="the learned CPG: learned here first if it does not exist"),
        DeclareLaunchArgument("teach_bag", default_value="", description="'' = the shipped reference walk"),
        DeclareLaunchArgument("cpg_params", default_value=PathJoinSubstitution([share, "config", "cpg_node.yaml"]),
                              description="cpg_node's parameter file"),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, "launch", "sim.launch.py"])),
            launch_arguments={n: LaunchConfiguration(n) for n in ("namespace", "lockstep", "rviz")}.items()),
        Node(package="nao_cpg", executable="cpg_node", namespace=LaunchConfiguration("namespace"), output="screen",
             parameters=[LaunchConfiguration("cpg_params"), {"model_file": LaunchConfiguration("model_file"),
                                                           "teach_bag": LaunchConfiguration("teach_bag"),
                                                           "autostart": True}]),
    ])
