"""dsgnav.spin.TakeLoop does the single-threaded executor's work for the recorder's and
the launcher's nodes: every message in order (with its info where the callback takes it),
service requests answered, client responses completing their futures."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def rclpy_ctx():
    import rclpy

    rclpy.init()
    yield rclpy
    rclpy.shutdown()


def _spin(loops, done, timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for loop in loops:
            loop.spin_once(0.01)
        if done():
            return True
    return False


def test_take_loop_takes_every_message_in_order_with_its_info(rclpy_ctx):
    from std_msgs.msg import String

    from dsgnav.spin import TakeLoop

    pub_node = rclpy_ctx.create_node("take_loop_pub")
    sub_node = rclpy_ctx.create_node("take_loop_sub")
    raw_got, msg_got = [], []
    sub_node.create_subscription(
        String, "take_loop_topic", lambda data, info: raw_got.append((data, info)), 100, raw=True
    )
    sub_node.create_subscription(String, "take_loop_topic", msg_got.append, 100)
    pub = pub_node.create_publisher(String, "take_loop_topic", 100)
    loop = TakeLoop(sub_node, take_period_s=0.02)
    try:
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # let the reliable writer match both readers
        for k in range(50):  # a burst: several per wake-up, taken whole
            pub.publish(String(data=f"m{k}"))
        assert _spin([loop], lambda: len(raw_got) == len(msg_got) == 50)
        from rclpy.serialization import deserialize_message

        assert [deserialize_message(d, String).data for d, _ in raw_got] == [
            f"m{k}" for k in range(50)
        ]
        assert [m.data for m in msg_got] == [f"m{k}" for k in range(50)]
        assert all(info["received_timestamp"] > 0 for _, info in raw_got)
    finally:
        pub_node.destroy_node()
        sub_node.destroy_node()


def test_take_loop_answers_services_and_completes_client_futures(rclpy_ctx):
    from rcl_interfaces.srv import GetParameters

    from dsgnav.spin import TakeLoop

    server = rclpy_ctx.create_node("take_loop_server")
    server.declare_parameter("answer", 42)
    caller = rclpy_ctx.create_node("take_loop_caller")
    client = caller.create_client(GetParameters, "/take_loop_server/get_parameters")
    loops = [TakeLoop(server), TakeLoop(caller)]
    try:
        assert client.wait_for_service(timeout_sec=20)
        fut = client.call_async(GetParameters.Request(names=["answer"]))
        assert _spin(loops, fut.done)
        assert fut.result().values[0].integer_value == 42
        assert not client._pending_requests  # the future's done callback ran
    finally:
        server.destroy_node()
        caller.destroy_node()


def test_take_loop_refuses_what_it_does_not_serve(rclpy_ctx):
    from dsgnav.spin import TakeLoop

    node = rclpy_ctx.create_node("take_loop_timer")
    try:
        node.create_timer(1.0, lambda: None)
        with pytest.raises(ValueError, match="timers"):
            TakeLoop(node)
    finally:
        node.destroy_node()
