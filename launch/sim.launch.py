"""sim_node: the pybullet NAO (and, with rviz:=true, RViz on config/nao.rviz). With tf_joints:=false
the joints' transforms come from robot_state_publisher (it reads joint_states and the URDF); sim_node
then puts only odom -> base_footprint -> base_link on tf.

    ros2 launch nao_cpg sim.launch.py [lockstep:=true] [use_sim_time:=true] [namespace:=/w0] [rviz:=true]
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import Command, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare("nao_cpg")
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the sim's topics and services"),
        DeclareLaunchArgument("lockstep", default_value="false",
                              description="wait (bounded) for the controller's command each tick"),
        DeclareLaunchArgument("use_sim_time", default_value="false", description="the nodes' clock: /clock"),
        DeclareLaunchArgument("sim_params", default_value=PathJoinSubstitution([share, "config", "sim_node.yaml"]),
                              description="sim_node's parameter file"),
        DeclareLaunchArgument("rviz", default_value="false", description="start RViz on config/nao.rviz"),
        DeclareLaunchArgument("tf_joints", default_value="true",
                              description="sim_node puts the joints on tf (false: robot_state_publisher does)"),
        # the nodes of other packages first: a launch that cannot find one stops before it starts ours
        Node(package="robot_state_publisher", executable="robot_state_publisher",
             namespace=LaunchConfiguration("namespace"), condition=UnlessCondition(LaunchConfiguration("tf_joints")),
             parameters=[{"robot_description": ParameterValue(
                 Command(["cat ", PathJoinSubstitution([share, "urdf", "nao.urdf"])]), value_type=str),
                 "use_sim_time": LaunchConfiguration("use_sim_time")}]),
        Node(package="rviz2", executable="rviz2", condition=IfCondition(LaunchConfiguration("rviz")),
             arguments=["-d", PathJoinSubstitution([share, "config", "nao.rviz"])],
             parameters=[{"use_sim_time": LaunchConfiguration("use_sim_time")}]),
        Node(package="nao_cpg", executable="sim_node", namespace=LaunchConfiguration("namespace"), output="screen",
             parameters=[LaunchConfiguration("sim_params"), {"lockstep": LaunchConfiguration("lockstep"),
                                                           "use_sim_time": LaunchConfiguration("use_sim_time"),
                                                           "tf_joints": LaunchConfiguration("tf_joints")}]),
    ])
