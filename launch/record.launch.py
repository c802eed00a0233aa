"""sim_node + walk_node + recorder_node: every bag holds the robot (robot_description, tf, tf_static)
beside its topics, so `ros2 bag play` shows it in RViz. Recording starts with
`ros2 service call /recorder_node/start std_srvs/srv/Trigger`, or at once with autostart:=true.

    ros2 launch nao_cpg record.launch.py [output_dir:=bags] [autostart:=true] [lockstep:=true]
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
        DeclareLaunchArgument("output_dir", default_value="bags", description="where each recording's bag goes"),
        DeclareLaunchArgument("autostart", default_value="false", description="record at once"),
        DeclareLaunchArgument("recorder_params",
                              default_value=PathJoinSubstitution([share, "config", "recorder_node.yaml"]),
                              description="recorder_node's parameter file"),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, "launch", "walk.launch.py"])),
            launch_arguments={n: LaunchConfiguration(n) for n in ("namespace", "lockstep", "rviz")}.items()),
        Node(package="nao_cpg", executable="recorder_node", namespace=LaunchConfiguration("namespace"),
             output="screen", parameters=[LaunchConfiguration("recorder_params"), {
                 "use_sim_time": True, "output_dir": LaunchConfiguration("output_dir"),
                 "autostart": LaunchConfiguration("autostart")}]),
    ])
