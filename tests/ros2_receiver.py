"""An independent ROS 2 subscriber for the tests: the cyclonedds package (PyPI; its wheel carries
Eclipse Cyclone DDS, no ROS install), with the message types declared here from their ROS
definitions. Prints "ready", then one JSON object per message received on
rt/PREFIX/joint_states ("joint_state": stamp, names, positions) and on rt/tf ("tf": the frames),
until IDLE seconds pass without one once one has arrived, or LIMIT seconds in all.

usage: python ros2_receiver.py DOMAIN PREFIX [IDLE] [LIMIT]
"""
import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


domain, prefix = int(sys.argv[1]), sys.argv[2].strip("/")
idle = float(sys.argv[3]) if len(sys.argv) > 3 else 3.0
limit = float(sys.argv[4]) if len(sys.argv) > 4 else 120.0
dp = DomainParticipant(domain)
qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000))
joints = DataReader(dp, Topic(dp, "rt/%s/joint_states" % prefix, JointState), qos=qos)
tf = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=qos)
print("ready", flush=True)
start, last = time.monotonic(), None
while time.monotonic() - start < limit:
    if last is not None and time.monotonic() - last > idle:
        break
    got = False
    for s in joints.take(N=100):
        if isinstance(s, JointState):
            got = True
            print(json.dumps({"joint_state": {
                "stamp": [s.header.stamp.sec, s.header.stamp.nanosec],
                "frame": s.header.frame_id, "name": list(s.name),
                "position": list(s.position)}}), flush=True)
    for s in tf.take(N=100):
        if isinstance(s, TFMessage):
            got = True
            print(json.dumps({"tf": [[t.header.frame_id, t.child_frame_id,
                                      [t.transform.translation.x, t.transform.translation.y,
                                       t.transform.translation.z],
                                      [t.transform.rotation.x, t.transform.rotation.y,
                                       t.transform.rotation.z, t.transform.rotation.w]]
                                     for t in s.transforms]}), flush=True)
    if got:
        last = time.monotonic()
    else:
        time.sleep(0.005)
