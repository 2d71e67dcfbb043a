"""Launch one simulated rotochute: simulator, marker estimator, teleop bridge, and (optionally) the recorder.

    ros2 launch rotochute_sim rotochute.launch.py [namespace:=rotochute] [real_time_factor:=1.0]
        [marker_noise_m:=0.0005] [record:=false] [bag:=rotochute_bag] [storage:=mcap]

Every node runs in ``namespace`` (default ``rotochute``: today's /rotochute/... topics);
a second vehicle is a second launch with ``namespace:=r2``. /clock, /cmd_vel, /joy,
/tf and /diagnostics are global. Drive it with teleop_twist_keyboard (/cmd_vel) or
joy_node (/joy, enable button 4 held). The executables are the package's console
scripts (setup.py entry points, installed to lib/rotochute_sim by setup.cfg).
"""

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription

PACKAGE = "rotochute_sim"


def generate_launch_description() -> LaunchDescription:
    """Simulator + estimator + teleop bridge in one namespace; the recorder when record:=true."""
    ns = LaunchConfiguration("namespace")
    args = [
        DeclareLaunchArgument("namespace", default_value="rotochute", description="namespace of the vehicle"),
        DeclareLaunchArgument(
            "real_time_factor", default_value="1.0", description="simulated s per wall s (0 = as fast as possible)"
        ),
        DeclareLaunchArgument("marker_noise_m", default_value="0.0005", description="Vicon marker noise, m"),
        DeclareLaunchArgument("record", default_value="false", description="also run the recorder"),
        DeclareLaunchArgument("bag", default_value="rotochute_bag", description="bag directory (must not exist)"),
        DeclareLaunchArgument("storage", default_value="mcap", description="bag storage: mcap or sqlite3"),
    ]
    sim = Node(
        package=PACKAGE,
        executable="sim_node",
        name="rotochute_sim",
        namespace=ns,
        output="screen",
        parameters=[
            {
                "real_time_factor": ParameterValue(LaunchConfiguration("real_time_factor"), value_type=float),
                "marker_noise_m": ParameterValue(LaunchConfiguration("marker_noise_m"), value_type=float),
            }
        ],
    )
    estimator = Node(
        package=PACKAGE, executable="estimator_node", name="rotochute_estimator", namespace=ns, output="screen"
    )
    teleop = Node(
        package=PACKAGE,
        executable="teleop_bridge",
        name="rotochute_teleop_bridge",
        namespace=ns,
        output="screen",
        parameters=[{"joy_require_enable": 1, "cmd_vel_type": "auto"}],
    )
    recorder = Node(
        package=PACKAGE,
        executable="recorder",
        name="rotochute_recorder",
        namespace=ns,
        output="screen",
        arguments=["-o", LaunchConfiguration("bag"), "--storage", LaunchConfiguration("storage")],
        condition=IfCondition(LaunchConfiguration("record")),
    )
    return LaunchDescription([*args, sim, estimator, teleop, recorder])
